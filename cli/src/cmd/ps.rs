use std::{
    collections::BTreeMap,
    process::ExitCode,
    time::{Duration, Instant},
};

use hitl_runtime::keys;
use zenoh::Wait;

/// List the live operators of every flow on the network, with their outputs' message rates.
///
/// Operators are found by their liveliness tokens; rates are counted over --seconds.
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
        "{:<16} {:<16} {:<16} {:>10}",
        "FLOW", "OPERATOR", "OUTPUT", "RATE (Hz)"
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
        if outputs.is_empty() {
            println!("{flow:<16} {op:<16} {:<16} {:>10}", "-", "-");
        }
        for (output, n) in outputs {
            println!(
                "{flow:<16} {op:<16} {output:<16} {:>10.1}",
                n as f64 / elapsed
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
