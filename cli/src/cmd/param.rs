//! `hitl-flow param list|get|set|dump`: an operator's params while the flow runs — read from
//! every operator (the SDK answers `param/get`), changed where the operator allows it
//! (`param/set`, checked as the flow file's params are), written as a `--params` file.

use std::{collections::BTreeMap, path::PathBuf, process::ExitCode, time::Duration};

use anyhow::Context;
use zenoh::Wait;

/// Read and change the params of a running flow's operators.
#[derive(Debug, clap::Subcommand)]
#[command(after_help = "Examples:\n  \
    hitl-flow param list sim-goto-tag\n  \
    hitl-flow param get sim-goto-tag/expert takeover_bearing_deg\n  \
    hitl-flow param set sim-goto-tag/expert takeover_bearing_deg 15\n  \
    hitl-flow param dump sim-goto-tag --out now.yaml   # then: hitl-flow up FLOW --params now.yaml")]
pub enum Command {
    /// Every operator's params as set in the flow and changed since (unset ones are the kind's
    /// defaults, `hitl-flow op --list`); `*` marks those `param set` may change.
    List {
        flow: String,
        #[command(flatten)]
        port: super::RemoteArg,
    },
    /// One operator's params (or one of them) as JSON.
    Get {
        /// FLOW/OPERATOR
        target: String,
        /// One param (a field inside one: `a.b`); all when left out.
        param: Option<String>,
        #[command(flatten)]
        port: super::RemoteArg,
    },
    /// Change one live param. The value is YAML, as in the flow file; the operator checks it as
    /// it checks its file's params, and a refused value leaves the running one in place (exit 1).
    Set {
        /// FLOW/OPERATOR
        target: String,
        param: String,
        value: String,
        #[command(flatten)]
        port: super::RemoteArg,
    },
    /// Every operator's params as a `--params` file (stdout, or --out FILE).
    Dump {
        flow: String,
        #[arg(long, value_name = "FILE")]
        out: Option<PathBuf>,
        #[command(flatten)]
        port: super::RemoteArg,
    },
}

/// How long each operator has to answer.
const TIMEOUT_S: f64 = 5.0;

pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::List { flow, port } => {
            for (operator, reply) in all(&flow, &port)? {
                let params = reply["params"].as_object().cloned().unwrap_or_default();
                let live: Vec<&str> = reply["live"]
                    .as_array()
                    .map(|names| names.iter().filter_map(|n| n.as_str()).collect())
                    .unwrap_or_default();
                println!("{operator}:");
                for (name, value) in &params {
                    let mark = if live.contains(&name.as_str()) {
                        "*"
                    } else {
                        " "
                    };
                    println!("  {mark} {name} = {value}");
                }
                if params.is_empty() {
                    println!("    (none set in the flow: the kind's defaults)");
                }
                if !live.is_empty() {
                    println!("    live (param set): {}", live.join(", "));
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Get {
            target,
            param,
            port,
        } => {
            let reply = ask(&target, hitl_sdk::keys::PARAM_GET, None, &port)?;
            let value = match &param {
                Some(path) => path
                    .split('.')
                    .try_fold(&reply["params"], |at, field| at.get(field))
                    .with_context(|| format!("{target} has no param '{path}'"))?,
                None => &reply["params"],
            };
            println!("{}", serde_json::to_string_pretty(value)?);
            Ok(ExitCode::SUCCESS)
        }
        Command::Set {
            target,
            param,
            value,
            port,
        } => {
            let value = hitl_launch::spec::yaml_value(&value).map_err(|e| anyhow::anyhow!(e))?;
            let request = serde_json::to_vec(&hitl_sdk::SetParam { param, value })?;
            let reply = ask(&target, hitl_sdk::keys::PARAM_SET, Some(request), &port)?;
            if reply["ok"].as_bool() == Some(true) {
                let previous = match &reply["previous"] {
                    serde_json::Value::Null => "the kind's default".to_owned(),
                    value => value.to_string(),
                };
                println!(
                    "{target}: {} = {} (was {previous})",
                    reply["param"].as_str().unwrap_or("?"),
                    reply["value"],
                );
                Ok(ExitCode::SUCCESS)
            } else {
                eprintln!(
                    "{target}: refused: {}",
                    reply["message"].as_str().unwrap_or("(no reason given)")
                );
                Ok(ExitCode::from(1))
            }
        }
        Command::Dump { flow, out, port } => {
            let params: BTreeMap<String, serde_json::Value> = all(&flow, &port)?
                .into_iter()
                .map(|(operator, reply)| (operator, reply["params"].clone()))
                .collect();
            // JSON is YAML: `--params` reads this back as it is.
            let text = format!(
                "# the params of flow '{flow}' as they ran (hitl-flow param dump); \
                 hitl-flow up FLOW --params FILE\n{}\n",
                serde_json::to_string_pretty(&params)?
            );
            match out {
                Some(file) => std::fs::write(&file, text)
                    .with_context(|| format!("cannot write {}", file.display()))?,
                None => print!("{text}"),
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn ask(
    target: &str,
    verb: &str,
    payload: Option<Vec<u8>>,
    port: &super::RemoteArg,
) -> anyhow::Result<serde_json::Value> {
    super::ask::ask(target, "an operator", verb, payload, TIMEOUT_S, port)
}

/// Every operator of `flow` that answers `param/get`, by name.
fn all(flow: &str, port: &super::RemoteArg) -> anyhow::Result<BTreeMap<String, serde_json::Value>> {
    let session = super::remote_session(port)?;
    let replies = session
        .get(hitl_sdk::keys::control(
            flow,
            "*",
            hitl_sdk::keys::PARAM_GET,
        ))
        .timeout(Duration::from_secs(3))
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot ask flow '{flow}': {e}"))?;
    let mut found = BTreeMap::new();
    while let Ok(reply) = replies.recv() {
        let Ok(sample) = reply.result() else { continue };
        let Some((_, operator, _)) = hitl_sdk::keys::parse_control(sample.key_expr().as_str())
        else {
            continue;
        };
        if let Ok(json) = serde_json::from_slice(&sample.payload().to_bytes()) {
            found.insert(operator.to_owned(), json);
        }
    }
    anyhow::ensure!(
        !found.is_empty(),
        "no operator of flow '{flow}' answered: is it running (`hitl-flow ps`)?"
    );
    Ok(found)
}
