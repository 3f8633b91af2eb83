//! `hitl-bench` without a subcommand: the SDK against raw Zenoh pub/sub, same payloads, same
//! run, two processes.
//!
//! Latency: the sender fires every 5 ms with its CLOCK_REALTIME send time (ns) in the first 8
//! bytes of the payload; the receiver records arrival − send. Throughput: the sender goes flat
//! out; the receiver counts over a fixed window. Reported as ratios SDK/raw (docs/benchmarks.md).

use std::{
    process::{Command, ExitCode, Stdio},
    time::Duration,
};

use anyhow::Context;
use serde::Deserialize;

/// The default benchmark's options: the SDK's hop against raw Zenoh.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Latency samples per payload size.
    #[arg(long, default_value_t = 2000)]
    pub samples: u64,
    /// Payload sizes in bytes.
    #[arg(long, value_delimiter = ',', default_value = "64,1024,1048576")]
    pub sizes: Vec<usize>,
    /// Seconds of flat-out sending per throughput measurement.
    #[arg(long, default_value_t = 3.0)]
    pub throughput_seconds: f64,
    /// Throughput rounds per size (raw and SDK alternate); the median of each is reported, since
    /// a flat-out run on a shared 2-core machine varies by tens of percent from run to run.
    #[arg(long, default_value_t = 3)]
    pub rounds: usize,
    /// Router port for the benchmark's own processes.
    #[arg(long, default_value_t = 7460)]
    pub port: u16,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Api {
    Raw,
    Sdk,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Measure {
    Latency,
    Throughput,
}

/// What a receiving peer prints (one JSON line) when done.
#[derive(Debug, Deserialize, serde::Serialize)]
pub struct Report {
    pub p50_us: f64,
    pub p99_us: f64,
    pub messages_per_s: f64,
    pub mb_per_s: f64,
    pub received: u64,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-flow -p hitl-bench` and run `target/release/hitl-bench`.");
    }
    let _router = hitl_launch::up::host_router(args.port)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .ok_or_else(|| anyhow::anyhow!("port {} is taken; pass --port", args.port))?;
    println!("| payload | measure | raw | sdk | sdk/raw |");
    println!("|---|---|---|---|---|");
    for &size in &args.sizes {
        let raw = measure(&args, Api::Raw, Measure::Latency, size)?;
        let sdk = measure(&args, Api::Sdk, Measure::Latency, size)?;
        println!(
            "| {} | latency p50 (µs) | {:.1} | {:.1} | {:.2} |",
            human(size),
            raw.p50_us,
            sdk.p50_us,
            sdk.p50_us / raw.p50_us
        );
        println!(
            "| {} | latency p99 (µs) | {:.1} | {:.1} | {:.2} |",
            human(size),
            raw.p99_us,
            sdk.p99_us,
            sdk.p99_us / raw.p99_us
        );
        let (raw, sdk) = median_throughput(&args, size)?;
        println!(
            "| {} | throughput (msg/s) | {:.0} | {:.0} | {:.2} |",
            human(size),
            raw.messages_per_s,
            sdk.messages_per_s,
            sdk.messages_per_s / raw.messages_per_s
        );
        println!(
            "| {} | throughput (MB/s) | {:.1} | {:.1} | {:.2} |",
            human(size),
            raw.mb_per_s,
            sdk.mb_per_s,
            sdk.mb_per_s / raw.mb_per_s
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Alternating raw and SDK throughput rounds; the round with the median messages/s of each.
fn median_throughput(args: &Args, size: usize) -> anyhow::Result<(Report, Report)> {
    let mut raw = Vec::new();
    let mut sdk = Vec::new();
    for _ in 0..args.rounds.max(1) {
        raw.push(measure(args, Api::Raw, Measure::Throughput, size)?);
        sdk.push(measure(args, Api::Sdk, Measure::Throughput, size)?);
    }
    let median = |mut reports: Vec<Report>| {
        reports.sort_by(|a, b| a.messages_per_s.total_cmp(&b.messages_per_s));
        reports.swap_remove(reports.len() / 2)
    };
    Ok((median(raw), median(sdk)))
}

fn human(size: usize) -> String {
    match size {
        s if s >= 1 << 20 => format!("{} MB", s >> 20),
        s if s >= 1 << 10 => format!("{} KB", s >> 10),
        s => format!("{s} B"),
    }
}

/// One measurement: a receiver and a sender process; the receiver's report.
pub fn measure(args: &Args, api: Api, what: Measure, size: usize) -> anyhow::Result<Report> {
    let exe = crate::exe::bench()?;
    let peer = |role: &str| {
        let mut command = Command::new(&exe);
        command.args([
            "peer",
            "--role",
            role,
            "--size",
            &size.to_string(),
            "--port",
            &args.port.to_string(),
        ]);
        command.args([
            "--samples",
            &args.samples.to_string(),
            "--seconds",
            &args.throughput_seconds.to_string(),
        ]);
        command.args(["--api", if api == Api::Raw { "raw" } else { "sdk" }]);
        command.args([
            "--measure",
            if what == Measure::Latency {
                "latency"
            } else {
                "throughput"
            },
        ]);
        command
    };
    let receiver = peer("receive")
        .stdout(Stdio::piped())
        .spawn()
        .context("cannot start the receiving peer")?;
    let mut sender = peer("send")
        .stdout(Stdio::null())
        .spawn()
        .context("cannot start the sending peer")?;
    let output = receiver.wait_with_output()?;
    let _ = sender.kill();
    let _ = sender.wait();
    anyhow::ensure!(
        output.status.success(),
        "receiving peer failed ({})",
        output.status
    );
    let line = String::from_utf8_lossy(&output.stdout);
    serde_json::from_str(line.trim())
        .with_context(|| format!("bad report from receiving peer: {line}"))
}

/// How long a peer waits for the other side before giving up.
pub(crate) const PEER_TIMEOUT: Duration = Duration::from_secs(20);
