use std::process::ExitCode;

/// Run a built-in operator in this process (what `up` starts), or list the built-in kinds.
///
/// Operators are started by `hitl-flow up`, which puts their wiring in the environment; to run
/// one by hand, take its environment from `hitl-flow up --print-env FILE`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The kind to run.
    #[arg(required_unless_present = "list")]
    kind: Option<String>,
    /// List the built-in kinds with their inputs, outputs and params.
    #[arg(long)]
    list: bool,
}

pub fn run(args: Args) -> ExitCode {
    let kinds = crate::builtins::all();
    if args.list {
        for kind in &kinds {
            println!("{} — {}", kind.kind, kind.summary);
            let ports = |ports: Vec<hitl_runtime::PortSpec>| {
                ports
                    .iter()
                    .map(|p| format!("{}: {}", p.name, p.type_name))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            println!("    inputs:  {}", ports((kind.inputs)()));
            println!("    outputs: {}", ports((kind.outputs)()));
            let schema = (kind.params_schema)();
            let params: Vec<String> = schema["properties"]
                .as_object()
                .map(|p| {
                    p.iter()
                        .map(|(name, s)| {
                            format!("{name} ({})", s["description"].as_str().unwrap_or("-"))
                        })
                        .collect()
                })
                .unwrap_or_default();
            println!(
                "    params:  {}",
                if params.is_empty() {
                    "none".into()
                } else {
                    params.join("; ")
                }
            );
        }
        return ExitCode::SUCCESS;
    }
    let wanted = args.kind.unwrap_or_default();
    match kinds.iter().find(|k| k.kind == wanted) {
        Some(kind) => (kind.main)(),
        None => {
            eprintln!("error: unknown operator kind '{wanted}'; `hitl-flow op --list` lists them");
            ExitCode::from(2)
        }
    }
}
