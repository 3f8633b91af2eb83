use std::{path::PathBuf, process::ExitCode};

/// Validate dataflow files without running them.
///
/// Reports every mistake at once — unknown fields and kinds, inputs naming no output, type
/// mismatches, bad params, missing programs, unknown machines — each with file:line:column, a
/// hint, and an error code explained in docs/errors/.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(required = true)]
    files: Vec<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut failed = 0;
    for file in &args.files {
        match super::load(file) {
            Some(dataflow) => println!(
                "{}: ok (flow '{}', {} operators)",
                file.display(),
                dataflow.name,
                dataflow.operators.len()
            ),
            None => failed += 1,
        }
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(super::EXIT_INVALID)
    })
}
