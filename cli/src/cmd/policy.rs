//! `hitl-flow policy load|info FLOW/OPERATOR`: hot-swap a running policy operator's model, or ask
//! which model it runs. Talks to the operator's control queryable over Zenoh.

use std::{
    path::PathBuf,
    process::ExitCode,
    time::{Duration, Instant},
};

use anyhow::Context;
use zenoh::Wait;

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
            let reply = ask(
                &target,
                hitl_sdk::keys::POLICY_LOAD,
                Some(bytes),
                timeout,
                port,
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
            let reply = ask(&target, hitl_sdk::keys::POLICY_INFO, None, 5.0, port)?;
            println!("{}", serde_json::to_string_pretty(&reply)?);
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn ask(
    target: &str,
    verb: &str,
    payload: Option<Vec<u8>>,
    timeout: f64,
    port: super::RemoteArg,
) -> anyhow::Result<serde_json::Value> {
    let (flow, operator) = target
        .split_once('/')
        .filter(|(f, o)| !f.is_empty() && !o.is_empty() && !o.contains('/'))
        .with_context(|| format!("'{target}' is not FLOW/OPERATOR (e.g. sim-goto-tag/policy)"))?;
    let session = super::remote_session(&port)?;
    let key = hitl_sdk::keys::control(flow, operator, verb);
    let timeout = Duration::try_from_secs_f64(timeout).context("--timeout must be positive")?;
    let zerr = |e: zenoh::Error| anyhow::anyhow!("{e}");
    let querier = session
        .declare_querier(&key)
        .timeout(timeout)
        .wait()
        .map_err(zerr)?;
    // A fresh session learns of the flow's queryables a moment after it opens, and an operator
    // just started declares its own a moment after it runs: a query sent before either would
    // find nobody. So it waits (within the timeout) until the operator is there to ask.
    let changes = querier.matching_listener().wait().map_err(zerr)?;
    let deadline = Instant::now() + timeout;
    while !querier.matching_status().wait().map_err(zerr)?.matching() {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            anyhow::bail!(
                "no operator answers at {key} within {:.0} s: is flow '{flow}' running, and '{operator}' a policy operator in it? (hitl-flow ps lists them)",
                timeout.as_secs_f64()
            );
        }
        changes.recv_timeout(left).map_err(zerr)?;
    }
    let mut get = querier.get();
    if let Some(bytes) = payload {
        get = get.payload(bytes);
    }
    let replies = get.wait().map_err(zerr)?;
    let reply = replies.recv().map_err(|_| {
        anyhow::anyhow!(
            "no answer from {target} within {:.0} s: is the flow running and '{operator}' a policy operator? (hitl-flow ps lists them)",
            timeout.as_secs_f64()
        )
    })?;
    let sample = reply
        .result()
        .map_err(|e| anyhow::anyhow!("{target} answered with an error: {e:?}"))?;
    let text = sample
        .payload()
        .try_to_string()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{target} answered something that is not JSON: {text}"))
}
