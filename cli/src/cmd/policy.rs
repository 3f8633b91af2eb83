//! `hitl-flow policy load|info FLOW/OPERATOR`: hot-swap a running policy operator's model, or ask
//! which model it runs. Talks to the operator's control queryable over Zenoh.

use std::{path::PathBuf, process::ExitCode};

use anyhow::Context;

/// Swap or inspect the model of a running `policy` operator.
#[derive(Debug, clap::Subcommand)]
#[command(after_help = "Examples:\n  \
    hitl-flow policy load sim-goto-tag/policy policies/goto-tag.onnx\n  \
    hitl-flow policy info sim-goto-tag/policy")]
pub enum Command {
    /// Send a model to the operator: it loads, checks and warms it off the inference path, then
    /// swaps it in between two inferences. A refused model (wrong shapes, not ONNX, NaN on a probe
    /// input) leaves the running one in place; the reason is printed and the exit code is 1.
    Load {
        /// FLOW/OPERATOR, as `hitl-flow ps` lists it.
        target: String,
        /// The .onnx file.
        model: PathBuf,
        /// Seconds to wait for the answer.
        #[arg(long, default_value_t = 30.0)]
        timeout: f64,
        #[command(flatten)]
        port: super::RemoteArg,
    },
    /// Print the model the operator runs (id, name, source), its contract, swaps and refusals.
    Info {
        /// FLOW/OPERATOR, as `hitl-flow ps` lists it.
        target: String,
        #[command(flatten)]
        port: super::RemoteArg,
    },
}

pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::Load {
            target,
            model,
            timeout,
            port,
        } => {
            let bytes = std::fs::read(&model)
                .with_context(|| format!("cannot read the model {}", model.display()))?;
            let reply = super::ask::ask(
                &target,
                "a policy operator",
                hitl_sdk::keys::POLICY_LOAD,
                Some(bytes),
                timeout,
                &port,
            )?;
            let ok = reply["ok"].as_bool().unwrap_or(false);
            let id = reply["model_id"].as_str().unwrap_or("?");
            let message = reply["message"].as_str().unwrap_or("");
            if ok {
                println!(
                    "{target}: model {id} ({}) loaded: {message}",
                    model.display()
                );
                Ok(ExitCode::SUCCESS)
            } else {
                eprintln!(
                    "{target}: model {id} ({}) refused: {message}",
                    model.display()
                );
                eprintln!("the operator keeps running its previous model");
                Ok(ExitCode::from(1))
            }
        }
        Command::Info { target, port } => {
            let reply = super::ask::ask(
                &target,
                "a policy operator",
                hitl_sdk::keys::POLICY_INFO,
                None,
                5.0,
                &port,
            )?;
            println!("{}", serde_json::to_string_pretty(&reply)?);
            Ok(ExitCode::SUCCESS)
        }
    }
}
