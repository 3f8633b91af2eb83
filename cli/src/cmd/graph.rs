use std::{path::PathBuf, process::ExitCode};

/// Draw a dataflow: Mermaid (paste into Markdown) or Graphviz DOT (`| dot -Tsvg > flow.svg`).
#[derive(Debug, clap::Args)]
pub struct Args {
    file: PathBuf,
    #[arg(long, value_enum, default_value = "mermaid")]
    format: Format,
    #[command(flatten)]
    overrides: super::overrides::OverrideArgs,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Format {
    Mermaid,
    Dot,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Some(dataflow) = super::load(&args.file, &args.overrides) else {
        return Ok(ExitCode::from(super::EXIT_INVALID));
    };
    match args.format {
        Format::Mermaid => print!("{}", hitl_launch::spec::to_mermaid(&dataflow)),
        Format::Dot => print!("{}", hitl_launch::spec::to_dot(&dataflow)),
    }
    Ok(ExitCode::SUCCESS)
}
