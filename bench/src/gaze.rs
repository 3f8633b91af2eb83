//! `hitl-bench gaze`: an eye tracker's samples through the flow, against LSL itself.
//!
//! A real LSL outlet (tests/python/lsl_gaze_outlet.py, pylsl, loopback only) pushes a 120 Hz
//! trace for --seconds; the flow is the `gaze` source (`lsl:`) and the `gaze_filter`, with the
//! probe (this executable) on both outputs. Beside it, the anchor: a plain pylsl inlet on the
//! same stream in its own process, the latency LSL itself has. Each sample is stamped with its
//! push time (the outlet's stamp on our clock), so push → topic is the probe's arrival − stamp;
//! the filter's adds its labelling delay. The CPU is each operator's own, from /proc, over the
//! trace.

use std::{
    path::PathBuf,
    process::{Child, Command, ExitCode, Stdio},
    time::{Duration, Instant},
};

use anyhow::Context;
use hitl_schemas::{FilteredGaze, Gaze};
use hitl_sdk::{now_ns, InputMode, Node};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::{
    cpu::{cpu_ticks, share},
    flows::{self, Scratch, Up},
    stats::{mark, us, Summary},
};

const PROBE: &str = "gaze_probe";
const RATE_HZ: f64 = 120.0;
/// The budgets (issue's table): push → `gaze` p99, delivered share, the source's CPU.
const BUDGET_P99_MS: f64 = 10.0;
const BUDGET_DELIVERED: f64 = 0.999;
const BUDGET_CPU: f64 = 0.10;

/// Gaze from an LSL outlet through the `gaze` source and the filter, against a plain pylsl
/// inlet.
///
/// Runs from the repository root (it starts operators/gaze/gaze.py and the test outlet with
/// the project's .venv). Prints push → topic latency p50/p99/max, the share delivered and each
/// operator's CPU, beside LSL's own push → inlet latency.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Seconds of gaze at 120 Hz.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// The Python with pylsl and the hitl_flow SDK (scripts/setup makes it).
    #[arg(long, default_value = ".venv/bin/python")]
    python: PathBuf,
    /// Router port for the flow.
    #[arg(long, default_value_t = 7466)]
    port: u16,
    /// Keep the generated flow, the report and the logs.
    #[arg(long)]
    keep: bool,
}

#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    /// Created once the probe's inputs are declared: the outlet starts only then, so the probe
    /// sees the stream from its first sample.
    #[arg(long)]
    ready: PathBuf,
    #[arg(long)]
    report: PathBuf,
}

#[derive(Debug, Default, Serialize, Deserialize)]
struct ProbeReport {
    /// Arrival − stamp, µs, per sample.
    raw_us: Vec<f64>,
    filtered_us: Vec<f64>,
}

/// The anchor's own summary, printed by its script.
#[derive(Debug, Deserialize)]
struct Anchor {
    count: usize,
    p50_ms: f64,
    p99_ms: f64,
    max_ms: f64,
}

/// A plain pylsl inlet: push → pull latency (both on this machine's LSL clock) of every sample.
const ANCHOR: &str = r#"
import json, sys, pylsl
name, seconds = sys.argv[1], float(sys.argv[2])
streams = pylsl.resolve_bypred(f"name='{name}'", 1, 60.0)
if not streams:
    sys.exit("anchor: no stream")
inlet = pylsl.StreamInlet(streams[0])
correction = inlet.time_correction(timeout=5.0)
inlet.open_stream(timeout=5.0)
lat, end = [], pylsl.local_clock() + seconds + 30.0
while pylsl.local_clock() < end:
    chunk, stamps = inlet.pull_chunk(timeout=1.0, min_samples=1)
    now = pylsl.local_clock()
    lat.extend((now - (t + correction)) * 1e3 for t in stamps)
    if not stamps and len(lat) >= int(seconds * 120) - 1:
        break
lat.sort()
pick = lambda p: lat[round((len(lat) - 1) * p)] if lat else 0.0
print(json.dumps({"count": len(lat), "p50_ms": pick(0.5), "p99_ms": pick(0.99), "max_ms": lat[-1] if lat else 0.0}))
"#;

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-flow -p hitl-bench` and run `target/release/hitl-bench gaze`.");
    }
    anyhow::ensure!(
        args.seconds >= 1.0 && args.seconds < 3600.0,
        "--seconds must be in [1, 3600)"
    );
    let repo = std::env::current_dir()?;
    let gaze_py = repo.join("operators/gaze/gaze.py");
    let outlet_py = repo.join("tests/python/lsl_gaze_outlet.py");
    let lsl_config = repo.join("configs/lsl/loopback.cfg");
    for file in [&gaze_py, &outlet_py, &lsl_config, &args.python] {
        anyhow::ensure!(
            file.exists(),
            "{} not found: run hitl-bench gaze from the repository root, after scripts/setup",
            file.display()
        );
    }
    // Absolute, but not resolved: a venv's python is a symlink, and only its own path is the venv.
    let python = repo.join(&args.python);
    let count = (args.seconds * RATE_HZ) as u64;
    let stream = format!("hitl-bench-{}", std::process::id());
    let mut scratch = Scratch::new("gaze")?;
    if args.keep {
        scratch.keep();
    }
    let report_path = scratch.path("gaze.json");
    let ready_path = scratch.path("probe.ready");
    let every = Some(InputMode::Every);
    let flow = json!({
        "name": "bench-gaze",
        "operators": {
            "gaze": {
                "run": [python.display().to_string(), gaze_py.display().to_string()],
                "outputs": { "raw": "Gaze" },
                "params": {
                    "source": format!("lsl:{stream}"),
                    "lsl_config": lsl_config.display().to_string(),
                },
            },
            "gaze_filter": {
                "op": "gaze_filter",
                "inputs": { "raw": flows::input("gaze/raw", every, Some(4096)) },
            },
            PROBE: {
                "run": [
                    crate::exe::bench()?.display().to_string(),
                    "gaze-probe",
                    "--report", report_path.display().to_string(),
                    "--ready", ready_path.display().to_string(),
                ],
                "inputs": {
                    "raw": flows::input("gaze/raw", every, Some(4096)),
                    "filtered": flows::input("gaze_filter/gaze", every, Some(4096)),
                },
            },
        },
    });
    let file = scratch.path("gaze.yaml");
    flows::write(&file, &flow)?;
    let _router = hitl_launch::up::host_router(args.port)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .ok_or_else(|| anyhow::anyhow!("port {} is taken; pass --port", args.port))?;
    eprintln!(
        "{} s of gaze at 120 Hz through the flow, beside a plain inlet…",
        args.seconds
    );
    let measured = (|| {
        let budget = Duration::try_from_secs_f64(args.seconds)? + Duration::from_secs(120);
        let mut up = Up::start(&file, args.port, PROBE, budget)?;
        let pids = [
            up.pid_of("gaze", Duration::from_secs(60))?,
            up.pid_of("gaze_filter", Duration::from_secs(60))?,
        ];
        wait_for_file(&mut up, &ready_path, Duration::from_secs(60))?;
        let lsl = |command: &mut Command| {
            command.env("LSLAPICFG", &lsl_config).stdin(Stdio::null());
        };
        let mut outlet = Command::new(&python);
        outlet
            .arg(&outlet_py)
            .args(["--name", &stream, "--duration", &args.seconds.to_string()])
            .arg("--truth")
            .arg(scratch.path("truth.csv"))
            .args(["--consumer-wait", "60"]);
        lsl(&mut outlet);
        let mut outlet = outlet
            .stderr(Stdio::piped())
            .spawn()
            .context("cannot start the outlet")?;
        // The CPU of the push alone: from the outlet's first consumer (the source's start-up,
        // its imports and the stream's resolution, is not the cost of a sample).
        let lines = outlet.stderr.take().context("the outlet's stderr")?;
        let mut lines = std::io::BufRead::lines(std::io::BufReader::new(lines));
        let connected = lines.any(|line| line.is_ok_and(|l| l.contains("connected; pushing")));
        anyhow::ensure!(connected, "the outlet found no consumer");
        // The anchor joins once the source is connected (the first consumer starts the push):
        // it measures latency, not delivery.
        let mut anchor = Command::new(&python);
        anchor
            .args(["-c", ANCHOR, &stream, &args.seconds.to_string()])
            .stdout(Stdio::piped());
        lsl(&mut anchor);
        let anchor = anchor.spawn().context("cannot start the anchor inlet")?;
        let before = pids.map(cpu_ticks);
        let started = Instant::now();
        // Drain the rest so the outlet never blocks on a full pipe.
        lines.for_each(drop);
        let status = outlet.wait().context("cannot wait for the outlet")?;
        let elapsed = started.elapsed();
        let after = pids.map(cpu_ticks);
        anyhow::ensure!(status.success(), "the outlet failed ({status})");
        let report: ProbeReport =
            flows::wait_report(&mut up, &report_path, Duration::from_secs(60))?;
        up.wait(Duration::from_secs(60))?;
        let anchor = read_anchor(anchor)?;
        let cpu = [0, 1].map(|i| share(before[i], after[i], elapsed));
        anyhow::Ok((report, anchor, cpu))
    })();
    let (report, anchor, cpu) = match measured {
        Ok(measured) => measured,
        Err(e) => {
            scratch.keep();
            return Err(e);
        }
    };
    print_table(count, &report, &anchor, cpu);
    Ok(ExitCode::SUCCESS)
}

/// Waits until `path` exists; an error if `up` ends first or after `timeout`.
fn wait_for_file(up: &mut Up, path: &std::path::Path, timeout: Duration) -> anyhow::Result<()> {
    let deadline = Instant::now() + timeout;
    while !path.exists() {
        anyhow::ensure!(
            up.exited()?.is_none() && Instant::now() < deadline,
            "the probe never started; the end of the flow's log:\n{}",
            up.tail()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    Ok(())
}

fn read_anchor(child: Child) -> anyhow::Result<Anchor> {
    let out = child.wait_with_output()?;
    anyhow::ensure!(
        out.status.success(),
        "the anchor inlet failed ({})",
        out.status
    );
    serde_json::from_slice(&out.stdout).context("the anchor's summary")
}

fn print_table(count: u64, report: &ProbeReport, anchor: &Anchor, cpu: [Option<f64>; 2]) {
    let ms = |v: &[f64]| Summary::of(&v.iter().map(|us| us / 1e3).collect::<Vec<_>>());
    let (raw, filtered) = (ms(&report.raw_us), ms(&report.filtered_us));
    let pct = |n: usize| 100.0 * n as f64 / count as f64;
    let cpu_text = |c: Option<f64>| c.map_or("—".into(), |c| format!("{:.1} %", 100.0 * c));
    println!("| path | samples | delivered | p50 (ms) | p99 (ms) | max (ms) | CPU (1 core) |");
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| anchor: push → a plain pylsl inlet (joins once the source is connected) | {} | — | {:.2} | {:.2} | {:.2} | — |",
        anchor.count,
        anchor.p50_ms,
        anchor.p99_ms,
        anchor.max_ms
    );
    println!(
        "| push → `gaze/raw` (the gaze source) | {} | {:.2} % | {:.2} | {:.2} | {:.2} | {} |",
        raw.count,
        pct(raw.count),
        raw.p50,
        raw.p99,
        raw.max,
        cpu_text(cpu[0])
    );
    println!(
        "| push → `gaze_filter/gaze` (+ its labelling delay) | {} | {:.2} % | {:.2} | {:.2} | {:.2} | {} |",
        filtered.count,
        pct(filtered.count),
        filtered.p50,
        filtered.p99,
        filtered.max,
        cpu_text(cpu[1])
    );
    println!();
    let delivered = raw.count as f64 / count as f64;
    println!(
        "{count} samples pushed at 120 Hz. Budgets: push → `gaze` p99 ≤ {BUDGET_P99_MS} ms: \
         {:.2} ms {} ({:.1}× the plain inlet's p99); delivered ≥ {:.1} %: {:.2} % {}; the \
         source's CPU ≤ {:.0} %: {} {}.",
        raw.p99,
        mark(raw.p99 <= BUDGET_P99_MS),
        raw.p99 / anchor.p99_ms.max(1e-3),
        BUDGET_DELIVERED * 100.0,
        delivered * 100.0,
        mark(delivered >= BUDGET_DELIVERED),
        BUDGET_CPU * 100.0,
        cpu_text(cpu[0]),
        mark(cpu[0].is_some_and(|c| c <= BUDGET_CPU))
    );
}

/// The probe: every sample of both outputs, its arrival − stamp, until the stream has been quiet
/// for 3 s (well after the outlet's end, so the operators are still there when the bench reads
/// their CPU time).
pub fn probe(args: ProbeArgs) -> anyhow::Result<ExitCode> {
    enum Arrival {
        Raw(Gaze),
        Filtered(FilteredGaze),
    }
    let node = Node::from_env()?;
    let mut events = node.events::<Arrival>();
    events.input("raw", Arrival::Raw)?;
    events.input("filtered", Arrival::Filtered)?;
    std::fs::write(&args.ready, b"")?;
    let mut report = ProbeReport::default();
    let mut last = Instant::now();
    let first_deadline = Instant::now() + Duration::from_secs(180);
    loop {
        let quiet = if report.raw_us.is_empty() {
            Instant::now() >= first_deadline
        } else {
            last.elapsed() >= Duration::from_secs(3)
        };
        if quiet || !node.is_running() {
            break;
        }
        let Some(event) = events.next_timeout(Duration::from_millis(100)) else {
            continue;
        };
        last = Instant::now();
        let now = now_ns();
        match event.value {
            Arrival::Raw(g) => report.raw_us.push(us(now, g.header.stamp_ns)),
            Arrival::Filtered(g) => report.filtered_us.push(us(now, g.header.stamp_ns)),
        }
    }
    flows::write_report(&args.report, &report)?;
    Ok(ExitCode::SUCCESS)
}
