use std::{
    collections::BTreeMap,
    process::ExitCode,
    time::{Duration, Instant},
};

use hitl_sdk::keys;
use zenoh::Wait;

/// List the live operators of every flow on the network, with their outputs' message rates.
///
/// Operators are found by their liveliness tokens; rates are counted over --seconds. MACHINE is
/// the agent that runs an operator placed on another machine (`hitl-flow agent --name`), else
/// the host of the flow's `up`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Seconds to count messages for.
    #[arg(long, default_value_t = 1.0)]
    seconds: f64,
    #[command(flatten)]
    port: super::RemoteArg,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let session = super::remote_session(&args.port)?;
    let zerr = |e: zenoh::Error| anyhow::anyhow!("{e}");
    let counts = std::sync::Arc::new(std::sync::Mutex::new(BTreeMap::<String, u64>::new()));
    let counter = std::sync::Arc::clone(&counts);
    let _subscriber = session
        .declare_subscriber(format!("{}/**", keys::ROOT))
        .callback(move |sample| {
            if let Ok(mut counts) = counter.lock() {
                *counts.entry(sample.key_expr().to_string()).or_default() += 1;
            }
        })
        .wait()
        .map_err(zerr)?;
    let replies = session
        .liveliness()
        .get(keys::ALL_ALIVE)
        .wait()
        .map_err(zerr)?;
    let mut alive = Vec::new();
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            if let Some((flow, op)) = keys::parse_alive(sample.key_expr().as_str()) {
                alive.push((flow.to_owned(), op.to_owned()));
            }
        }
    }
    let machines = machines(&session);
    let window = Duration::try_from_secs_f64(args.seconds).unwrap_or(Duration::from_secs(1));
    let start = Instant::now();
    std::thread::sleep(window);
    let elapsed = start.elapsed().as_secs_f64();
    let counts = counts.lock().map(|c| c.clone()).unwrap_or_default();
    alive.sort();
    if alive.is_empty() {
        println!("no live operators at {}", args.port.describe());
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{:<16} {:<16} {:<16} {:<16} {:>10}",
        "FLOW", "OPERATOR", "MACHINE", "OUTPUT", "RATE (Hz)"
    );
    for (flow, op) in &alive {
        let outputs: Vec<(&str, u64)> = counts
            .iter()
            .filter_map(|(key, n)| {
                keys::parse_data(key)
                    .filter(|(f, o, _)| f == flow && o == op)
                    .map(|(_, _, out)| (out, *n))
            })
            .collect();
        let machine = machines
            .get(&(flow.clone(), op.clone()))
            .or_else(|| machines.get(&(flow.clone(), String::new())))
            .map_or("-", String::as_str);
        if outputs.is_empty() {
            println!("{flow:<16} {op:<16} {machine:<16} {:<16} {:>10}", "-", "-");
        }
        for (output, n) in outputs {
            println!(
                "{flow:<16} {op:<16} {machine:<16} {output:<16} {:>10.1}",
                n as f64 / elapsed
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Where operators run: `(flow, operator)` → the agent that runs it, and `(flow, "")` → the
/// host of the flow's `up` (everything else).
fn machines(session: &zenoh::Session) -> BTreeMap<(String, String), String> {
    let mut machines = BTreeMap::new();
    let ask = |key: &str, query: bool| {
        let replies = if query {
            session.get(key).timeout(Duration::from_secs(1)).wait()
        } else {
            session
                .liveliness()
                .get(key)
                .timeout(Duration::from_secs(1))
                .wait()
        };
        let mut samples = Vec::new();
        if let Ok(replies) = replies {
            while let Ok(reply) = replies.recv() {
                if let Ok(sample) = reply.result() {
                    samples.push((
                        sample.key_expr().to_string(),
                        sample.payload().to_bytes().into_owned(),
                    ));
                }
            }
        }
        samples
    };
    for (key, _) in ask(&keys::owners("*"), false) {
        // hitl/<flow>/@up/<host>-<pid>
        let mut chunks = key.split('/').skip(1);
        if let (Some(flow), Some(owner)) = (chunks.next(), chunks.nth(1)) {
            let host = owner.rsplit_once('-').map_or(owner, |(host, _)| host);
            machines.insert((flow.to_owned(), String::new()), host.to_owned());
        }
    }
    for (_, payload) in ask(keys::ALL_AGENTS_INFO, true) {
        if let Ok(info) = serde_json::from_slice::<hitl_launch::remote::protocol::Info>(&payload) {
            for flow in info.flows {
                for op in flow.operators.into_keys() {
                    machines.insert((flow.flow.clone(), op), info.agent.clone());
                }
            }
        }
    }
    machines
}
