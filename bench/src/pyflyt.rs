//! `hitl-bench pyflyt`: the whole goto-tag flow on the sim's PyFlyt engine, against the builtin
//! engine in the same sitting.
//!
//! Three runs of `--episodes N` from the evaluation starts: the shipped flow on the builtin
//! engine (the anchor), the same flow on PyFlyt (dataflows/pyflyt-goto-tag.yaml), and the
//! scripted expert flying demonstrations on PyFlyt (dataflows/sim-collect.yaml with
//! pyflyt-goto-tag's sim). In each a probe (this executable) takes every camera frame and
//! vehicle state as they arrive: the rate delivered, render (exposure → publish) and exposure →
//! topic; the sim reports the frames it skipped because rendering was still busy; each
//! operator's CPU (the sim's engine processes apart) comes from /proc; the outcomes from `up`.

use std::{
    path::{Path, PathBuf},
    process::ExitCode,
    time::{Duration, Instant},
};

use hitl_schemas::{Image, VehicleState};
use hitl_sdk::{now_ns, InputMode, Node};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::{
    cpu::{cpu_ticks, share},
    flows::{self, Scratch, Up},
    stats::{mark, Summary},
};

const PROBE: &str = "pyflyt_probe";
/// The budgets (issue's table and text): frames delivered, expert demonstrations' success.
const BUDGET_FPS: f64 = 25.0;
const BUDGET_EXPERT_SUCCESS: f64 = 0.8;

/// The goto-tag flow on the PyFlyt engine and on the builtin one, episodes from the evaluation
/// starts.
///
/// Runs from the repository root after `scripts/setup --with pyflyt`. Prints, per run: the
/// episodes' outcomes, frames delivered per second, render and exposure → topic p50/p99, frames
/// skipped, vehicle states per second, and each operator's CPU.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Episodes per run (the table: 20).
    #[arg(long, default_value_t = 20)]
    pub(crate) episodes: u64,
    /// Router port for the flows.
    #[arg(long, default_value_t = 7468)]
    pub(crate) port: u16,
    /// Keep the generated flows, reports and logs.
    #[arg(long)]
    pub(crate) keep: bool,
}

#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    #[arg(long)]
    report: PathBuf,
}

/// A frame as the probe saw it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct Frame {
    stamp_ns: u64,
    sent_ns: u64,
    arrived_ns: u64,
}

#[derive(Debug, Default, Serialize, Deserialize)]
struct ProbeReport {
    frames: Vec<Frame>,
    /// Arrival times of the vehicle's states (ns since the epoch).
    states: Vec<u64>,
}

/// One run's numbers.
struct Measured {
    label: &'static str,
    outcome: String,
    successes: u64,
    report: ProbeReport,
    skipped: Option<String>,
    /// Operator (or engine process) and its share of one core.
    cpu: Vec<(String, Option<f64>)>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-flow -p hitl-bench` and run `target/release/hitl-bench pyflyt`.");
    }
    anyhow::ensure!(
        (1..=500).contains(&args.episodes),
        "--episodes must be in [1, 500]"
    );
    let repo = std::env::current_dir()?;
    let dataflows = repo.join("dataflows");
    anyhow::ensure!(
        repo.join(".venv-pyflyt/bin/python").is_file(),
        "no .venv-pyflyt here: run hitl-bench pyflyt from the repository root, after \
         `scripts/setup --with pyflyt`"
    );
    let mut scratch = Scratch::new("pyflyt")?;
    if args.keep {
        scratch.keep();
    }
    let pyflyt = flows::load(&dataflows.join("pyflyt-goto-tag.yaml"))?;
    let pyflyt_sim = flows::operator(flows::of_kind(&pyflyt, "sim")?, &dataflows, |_| true);
    let runs = [
        ("builtin engine, shipped policy", "sim-goto-tag.yaml", None),
        (
            "PyFlyt engine, shipped policy",
            "pyflyt-goto-tag.yaml",
            None,
        ),
        (
            "PyFlyt engine, scripted expert",
            "sim-collect.yaml",
            Some(pyflyt_sim),
        ),
    ];
    let mut results = Vec::new();
    for (label, file, sim) in runs {
        let flow = bench_flow(&dataflows.join(file), sim, &scratch)?;
        eprintln!("{label}: {} episodes…", args.episodes);
        match measure(&scratch, label, &flow, args.episodes, args.port) {
            Ok(measured) => results.push(measured),
            Err(e) => {
                scratch.keep();
                return Err(e);
            }
        }
    }
    print_table(args.episodes, &results);
    Ok(ExitCode::SUCCESS)
}

/// The shipped flow `file` with the probe added, its recorder writing to the scratch directory
/// and, when given, `sim` in place of its own.
fn bench_flow(file: &Path, sim: Option<Value>, scratch: &Scratch) -> anyhow::Result<Value> {
    let dataflow = flows::load(file)?;
    let base = file.parent().unwrap_or(Path::new("."));
    let mut operators = serde_json::Map::new();
    for op in &dataflow.operators {
        let mut value = flows::operator(op, base, |_| true);
        if op.id == "sim" {
            if let Some(sim) = &sim {
                value = sim.clone();
            }
        }
        if op.id == "recorder" {
            value["params"]["dir"] = json!(scratch.path("recordings").display().to_string());
        }
        operators.insert(op.id.to_string(), value);
    }
    let report = scratch.path(&format!("{}.json", dataflow.name));
    operators.insert(
        PROBE.into(),
        json!({
            "run": [
                crate::exe::bench()?.display().to_string(),
                "pyflyt-probe",
                "--report", report.display().to_string(),
            ],
            "inputs": {
                "image": flows::input("sim/image", Some(InputMode::Every), Some(256)),
                "state": flows::input("sim/state", Some(InputMode::Every), Some(256)),
            },
        }),
    );
    Ok(json!({ "name": format!("bench-{}", dataflow.name), "operators": operators }))
}

fn measure(
    scratch: &Scratch,
    label: &'static str,
    flow: &Value,
    episodes: u64,
    port: u16,
) -> anyhow::Result<Measured> {
    let name = flow["name"].as_str().unwrap_or("bench").to_owned();
    let file = scratch.path(&format!("{name}.yaml"));
    flows::write(&file, flow)?;
    let report_path = scratch.path(&format!("{}.json", name.trim_start_matches("bench-")));
    let budget = Duration::from_secs(60 + 30 * episodes);
    let mut up = Up::start_for_episodes(&file, port, episodes, budget)?;
    let mut pids = Vec::new();
    for op in ["sim", "apriltag", "policy", "expert", "task", "arbiter"] {
        if flow["operators"].get(op).is_some() {
            pids.push((op.to_owned(), up.pid_of(op, Duration::from_secs(60))?));
        }
    }
    let cpu = sample_cpu(&mut up, pids, budget)?;
    up.wait(Duration::from_secs(60))?;
    let report: ProbeReport = flows::wait_report(&mut up, &report_path, Duration::from_secs(10))?;
    let log = up.log();
    let outcome = log
        .lines()
        .find_map(|l| l.split_once("stopped cleanly (").map(|(_, r)| r))
        .map(|r| r.strip_suffix(')').unwrap_or(r).to_owned())
        .unwrap_or_else(|| "no summary".into());
    let successes = outcome
        .split_once(": ")
        .and_then(|(_, r)| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    let skipped = log
        .lines()
        .find_map(|l| l.split_once("camera: ").map(|(_, r)| r.to_owned()))
        // "147 of 1110 frames skipped, rendering took longer than a frame period"
        .map(|r| r.split(',').next().unwrap_or_default().to_owned());
    Ok(Measured {
        label,
        outcome,
        successes,
        report,
        skipped,
        cpu,
    })
}

/// Each operator's share of one core over the run, and the sim's engine processes (its
/// children) apart: read every half second until `up` exits, first reading to last.
fn sample_cpu(
    up: &mut Up,
    mut pids: Vec<(String, u32)>,
    timeout: Duration,
) -> anyhow::Result<Vec<(String, Option<f64>)>> {
    type Reading = Option<(u64, Instant)>;
    let deadline = Instant::now() + timeout;
    let mut readings: Vec<(Reading, Reading)> = vec![(None, None); pids.len()];
    // From the first episode on: starting (PyFlyt compiles its controllers, seconds of CPU) is
    // not flying.
    while !up.log().contains("episode 1 (") && up.exited()?.is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
    }
    while up.exited()?.is_none() && Instant::now() < deadline {
        if let Some(&(_, sim)) = pids.iter().find(|(name, _)| name == "sim") {
            for child in children(sim) {
                if !pids.iter().any(|(_, pid)| *pid == child) {
                    pids.push((format!("sim's {}", role(child)), child));
                    readings.push((None, None));
                }
            }
        }
        for ((_, pid), (first, last)) in pids.iter().zip(readings.iter_mut()) {
            if let Some(ticks) = cpu_ticks(*pid) {
                let now = (ticks, Instant::now());
                first.get_or_insert(now);
                *last = Some(now);
            }
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    Ok(pids
        .into_iter()
        .zip(readings)
        .map(|((name, _), (first, last))| {
            let cpu = match (first, last) {
                (Some((a, t0)), Some((b, t1))) => share(Some(a), Some(b), t1.duration_since(t0)),
                _ => None,
            };
            (name, cpu)
        })
        .collect())
}

/// The children of `pid` (its main thread's, which is where the sim starts its engine).
fn children(pid: u32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|p| p.parse().ok())
        .collect()
}

/// An engine process's role: the last word of its command line (`worker.py physics`).
fn role(pid: u32) -> String {
    let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let role = cmdline
        .split(|b| *b == 0)
        .rfind(|w| !w.is_empty())
        .map(|w| String::from_utf8_lossy(w).into_owned());
    match role.as_deref() {
        Some("physics") => "PyFlyt physics".into(),
        Some("camera") => "pybullet camera".into(),
        _ => format!("child {pid}"),
    }
}

fn print_table(episodes: u64, results: &[Measured]) {
    println!("| run | episodes | frames delivered (fps) | render p50 / p99 (ms) | exposure → topic p50 / p99 (ms) | skipped | states (Hz) |");
    println!("|---|---|---|---|---|---|---|");
    for m in results {
        let frames = &m.report.frames;
        let ms = |f: &dyn Fn(&Frame) -> u64| {
            Summary::of(&frames.iter().map(|s| f(s) as f64 / 1e6).collect::<Vec<_>>())
        };
        let render = ms(&|f| f.sent_ns.saturating_sub(f.stamp_ns));
        let topic = ms(&|f| f.arrived_ns.saturating_sub(f.stamp_ns));
        println!(
            "| {} | {} | {:.1} | {:.1} / {:.1} | {:.1} / {:.1} | {} | {:.1} |",
            m.label,
            m.outcome,
            rate(frames.iter().map(|f| f.arrived_ns)),
            render.p50,
            render.p99,
            topic.p50,
            topic.p99,
            m.skipped.as_deref().unwrap_or("none reported"),
            rate(m.report.states.iter().copied()),
        );
    }
    println!();
    println!("| run | CPU, share of one core |");
    println!("|---|---|");
    for m in results {
        let cpu: Vec<String> = m
            .cpu
            .iter()
            .map(|(name, c)| match c {
                Some(c) => format!("{name} {:.0} %", 100.0 * c),
                None => format!("{name} —"),
            })
            .collect();
        println!("| {} | {} |", m.label, cpu.join(", "));
    }
    println!();
    let fps = results
        .get(1)
        .map_or(0.0, |m| rate(m.report.frames.iter().map(|f| f.arrived_ns)));
    let expert = results
        .get(2)
        .map_or(0.0, |m| m.successes as f64 / episodes as f64);
    println!(
        "Budgets: PyFlyt frames delivered ≥ {BUDGET_FPS} fps: {fps:.1} {}; the expert's \
         demonstrations on PyFlyt ≥ {:.0} % success: {:.0} % {}.",
        mark(fps >= BUDGET_FPS),
        100.0 * BUDGET_EXPERT_SUCCESS,
        100.0 * expert,
        mark(expert >= BUDGET_EXPERT_SUCCESS)
    );
}

/// Arrivals per second over their span.
fn rate(arrivals: impl Iterator<Item = u64>) -> f64 {
    let arrivals: Vec<u64> = arrivals.collect();
    match (arrivals.first(), arrivals.last()) {
        (Some(a), Some(b)) if b > a => (arrivals.len() - 1) as f64 / ((b - a) as f64 / 1e9),
        _ => 0.0,
    }
}

/// The probe: every frame and state until the flow stops it.
pub fn probe(args: ProbeArgs) -> anyhow::Result<ExitCode> {
    let node = Node::from_env()?;
    let mut images = node.input::<Image>("image")?;
    let mut states = node.input::<VehicleState>("state")?;
    let mut report = ProbeReport::default();
    while node.is_running() {
        if let Some(image) = images.recv_timeout(Duration::from_millis(5))? {
            report.frames.push(Frame {
                stamp_ns: image.header.stamp_ns,
                sent_ns: image.chain.hops.last().map_or(0, |h| h.sent_ns),
                arrived_ns: now_ns(),
            });
        }
        while states.try_recv()?.is_some() {
            report.states.push(now_ns());
        }
    }
    flows::write_report(&args.report, &report)?;
    Ok(ExitCode::SUCCESS)
}
