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
        crate::restore_default_sigpipe();
        for kind in &kinds {
            print_kind(kind);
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

/// One kind for `--list`: summary, ports with their types, one param per line.
fn print_kind(kind: &hitl_sdk::BuiltinKind) {
    println!("{} — {}", kind.kind, kind.summary);
    let inputs = if kind.any_inputs {
        "any name, any known type (\"**\": every output of the flow)".to_owned()
    } else {
        hitl_sdk::PortSpec::describe(&(kind.inputs)())
    };
    println!("    inputs:  {inputs}");
    println!(
        "    outputs: {}",
        hitl_sdk::PortSpec::describe(&(kind.outputs)())
    );
    let clock = match kind.clock {
        hitl_sdk::ClockRole::WallOnly => "wall only (refused in a `clock: sim` flow)",
        hitl_sdk::ClockRole::Follows => "wall or flow time (`clock: sim`)",
        hitl_sdk::ClockRole::Master => "wall, or advances flow time (`clock: sim`)",
    };
    println!("    clock:   {clock}");
    let schema = (kind.params_schema)();
    let params = schema["properties"]
        .as_object()
        .cloned()
        .unwrap_or_default();
    if params.is_empty() {
        println!("    params:  none");
    } else {
        println!("    params:");
        let width = params.keys().map(String::len).max().unwrap_or(0);
        for (name, param) in &params {
            println!(
                "      {name:<width$}  {}",
                param["description"]
                    .as_str()
                    .unwrap_or("")
                    .split_whitespace()
                    .collect::<Vec<_>>()
                    .join(" ")
            );
        }
    }
    println!();
}
