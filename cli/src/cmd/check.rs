mod agents;

use std::{path::PathBuf, process::ExitCode};

/// Validate dataflow files without running them.
///
/// Reports every mistake at once — unknown fields and kinds, inputs naming no output, type
/// mismatches, bad params, missing programs, unknown machines — each with file:line:column, a
/// hint, and an error code explained in docs/errors/.
///
/// A flow that places operators on other machines is also checked there: each agent it names
/// is asked, where it can be reached (through a running `up`, or --connect to the agent),
/// whether it could run them — its build, its root, their params' files there. Nothing
/// starts. An agent out of reach is said so; --local skips asking.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow check dataflows/example.yaml\n  \
    hitl-flow check dataflows/sim-goto-tag.yaml --set policy.model=my.onnx   # with a param changed\n  \
    hitl-flow check field.yaml --connect tcp/192.168.1.20:7451    # ask the drone's agent too")]
pub struct Args {
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Check on this machine only; do not ask the agents.
    #[arg(long)]
    local: bool,
    #[command(flatten)]
    overrides: super::overrides::OverrideArgs,
    #[command(flatten)]
    remote: super::RemoteArg,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let mut failed = 0;
    for file in &args.files {
        match super::load(file, &args.overrides) {
            Some(dataflow) => {
                // The `run:` operators that check their own params (`check: true`).
                if !super::self_checked(&dataflow)? {
                    failed += 1;
                    continue;
                }
                // "ok" is the verdict on the whole flow, so it waits for the agents' answers.
                if args.local || agents::ask(file, &dataflow, &args.remote)? {
                    println!(
                        "{}: ok (flow '{}', {} operators)",
                        file.display(),
                        dataflow.name,
                        dataflow.operators.len()
                    );
                } else {
                    failed += 1;
                }
            }
            None => failed += 1,
        }
    }
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(super::EXIT_INVALID)
    })
}
