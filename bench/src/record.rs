//! `hitl-bench record`: the recorder under the nominal flow for a long time (the soak), and
//! how far beyond it the recorder goes before it loses anything (the headroom).
//!
//! Soak ([`soak`]): the shipped flow runs as it is, recorder included, for `--duration`; the
//! run's manifest gives, per input, what arrived, what went missing (seq gaps), what was dropped
//! (the writer's queue full) and what did not decode — all must be 0 — and the rates measured;
//! `/proc` gives the recorder's CPU, the run directory its write throughput.
//!
//! Headroom ([`headroom`]): a stretch of a recording of that flow (the soak's own) is replayed
//! by a load operator ([`load`]) over real Zenoh into a flow of just a recorder, at k × the
//! recorded pace, one window per k, until something is lost; the anchor is k = 1, the same run.

mod headroom;
pub mod load;
mod sample;
mod soak;
mod watch;

use std::{path::PathBuf, process::ExitCode, time::Duration};

use anyhow::Context;
use serde::Serialize;

use crate::flows::{self, Scratch};

pub use load::LoadArgs;

/// The nominal rates, by type: 30 Hz camera, 100 Hz IMU, 50 Hz control.
const NOMINAL_HZ: &[(&str, f64)] = &[("Image", 30.0), ("Imu", 100.0), ("ControlTick", 50.0)];
/// The headroom the recorder should have (docs/benchmarks.md).
const GOAL: f64 = 5.0;
/// Seconds `up` gives the recorder to write out its queue once the flow stops.
const GRACE_S: u32 = 30;
/// MiB written for the disk's anchor.
const DISK_ANCHOR_MIB: usize = 512;

/// Recorder soak and headroom: the flow recorded for --duration with nothing lost, what the
/// recorder costs, and the highest multiple of that flow it records without loss.
///
/// Soak: runs --flow (it must have a `recorder`) as it is, recording into a scratch directory,
/// for --duration; prints, from the run's manifest, every input's measured rate, received,
/// written, lost (seq gaps) and dropped (writer behind) counts, the undecodable count, and the
/// recorder's CPU (from /proc, % of one core) and write throughput.
///
/// Headroom: replays --span of the soak's recording (or of --replay) — the same message types,
/// sizes, contents and timing — over Zenoh into a flow of just a recorder with the flow's
/// recorder params, at each of --factors × the recorded pace for --window, stopping at the
/// first that loses anything, then --bisect steps between the last clean and the first lossy
/// one. Prints each step and the highest multiple recorded with zero loss, and why loss began.
///
/// Build with `--release` first: `cargo build --release -p hitl-flow -p hitl-bench`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-bench record                                   # 10 min soak, then the headroom\n  \
    hitl-bench record --duration 20s --window 5s        # a quick look\n  \
    hitl-bench record --duration 0 --replay RUN_DIR     # the headroom alone, from a recording\n  \
    hitl-bench record --duration 0 --replay RUN_DIR --zstd-level 1   # what zstd costs")]
pub struct Args {
    /// The flow to soak; its recorder's params are the headroom's too.
    #[arg(long, default_value = "dataflows/sim-goto-tag.yaml")]
    flow: PathBuf,
    /// How long the soak records: seconds, or with a unit (20s, 10m, 1h); 0 skips the soak
    /// (the headroom then needs --replay).
    #[arg(long, default_value = "10m", value_parser = parse_duration)]
    duration: Duration,
    /// How long the load runs at each multiple.
    #[arg(long, default_value = "20s", value_parser = parse_duration)]
    window: Duration,
    /// Multiples of the nominal flow, tried in turn until one loses something.
    #[arg(long, value_delimiter = ',', default_value = "1,2,5,10,20,50")]
    factors: Vec<f64>,
    /// Steps halfway between the last clean multiple and the first lossy one, after the above.
    #[arg(long, default_value_t = 2)]
    bisect: usize,
    /// How much of the recording the load replays (over and over): the flying part of the
    /// longest episode, from its start.
    #[arg(long, default_value = "10s", value_parser = parse_duration)]
    span: Duration,
    /// A run directory (with manifest.json) whose recording the load replays instead of the
    /// soak's.
    #[arg(long, value_name = "RUN_DIR")]
    replay: Option<PathBuf>,
    /// The recorder's zstd level in both parts instead of the flow's (1 fastest to 19): what
    /// compression costs in headroom.
    #[arg(long, value_name = "LEVEL", value_parser = clap::value_parser!(u32).range(1..=19))]
    zstd_level: Option<u32>,
    /// The soak only.
    #[arg(long)]
    no_headroom: bool,
    /// Also write the whole report as JSON to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Router port for the benchmark's flows.
    #[arg(long, default_value_t = 7464)]
    port: u16,
    /// Keep the generated flows, the recordings, the reports and the logs (mind the disk: a
    /// headroom step at 10× writes about a GB).
    #[arg(long)]
    keep: bool,
}

/// Everything `hitl-bench record` measured (`--json`).
#[derive(Debug, Serialize)]
struct Report {
    cores: usize,
    loadavg_before: String,
    loadavg_after_soak: Option<String>,
    loadavg_after: String,
    disk_write_mb_s: f64,
    soak: Option<soak::Soak>,
    headroom: Option<headroom::Headroom>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-flow -p hitl-bench` and run `target/release/hitl-bench record`.");
    }
    anyhow::ensure!(
        !args.duration.is_zero() || args.replay.is_some() || args.no_headroom,
        "--duration 0 skips the soak: name the recording to replay with --replay RUN_DIR"
    );
    anyhow::ensure!(
        args.factors.iter().all(|k| k.is_finite() && *k > 0.0),
        "--factors must be positive numbers, e.g. 1,2,5,10"
    );
    anyhow::ensure!(
        !args.window.is_zero() && !args.span.is_zero(),
        "--window and --span must be positive"
    );
    crate::exe::hitl_flow()?;
    let mut shipped = flows::load(&args.flow)?;
    let recorder_id = flows::of_kind(&shipped, "recorder")
        .with_context(|| format!("{} has no recorder to measure", args.flow.display()))?
        .id
        .clone();
    if let Some(level) = args.zstd_level {
        for op in shipped
            .operators
            .iter_mut()
            .filter(|op| op.id == recorder_id)
        {
            if !op.params.is_object() {
                op.params = serde_json::json!({});
            }
            op.params["zstd_level"] = serde_json::json!(level);
        }
    }
    let recorder = flows::of_kind(&shipped, "recorder")?.clone();
    let mut scratch = Scratch::new("record")?;
    if args.keep {
        scratch.keep();
    }
    let _router = hitl_launch::up::host_router(args.port)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .ok_or_else(|| anyhow::anyhow!("port {} is taken; pass --port", args.port))?;
    let loadavg_before = watch::loadavg();
    let disk_write_mb_s = watch::disk_write_mb_s(&scratch.dir, DISK_ANCHOR_MIB)?;
    let outcome = (|| {
        let soak = if args.duration.is_zero() {
            None
        } else {
            let rec_dir = scratch.path("soak");
            let file = scratch.path("soak.yaml");
            flows::write(&file, &soak::flow(&shipped, &recorder.id, &rec_dir)?)?;
            eprintln!(
                "soak: {} for {:.0} s (load average {loadavg_before})…",
                args.flow.display(),
                args.duration.as_secs_f64()
            );
            Some(soak::run(
                &args.flow,
                &file,
                &recorder.id,
                &rec_dir,
                args.duration,
                args.port,
            )?)
        };
        let loadavg_after_soak = soak.as_ref().map(|_| watch::loadavg());
        let headroom = if args.no_headroom {
            None
        } else {
            let run_dir = match (&args.replay, &soak) {
                (Some(dir), _) => dir.clone(),
                (None, Some(soak)) => soak.run_dir.clone(),
                (None, None) => anyhow::bail!("no recording to replay: pass --replay RUN_DIR"),
            };
            let file = headroom::pick(&run_dir)?;
            let span_ns = u64::try_from(args.span.as_nanos()).unwrap_or(u64::MAX);
            let sample = sample::read(&file, span_ns, |t| load::REPLAYED.contains(&t))?;
            let plan = headroom::Plan {
                factors: args.factors.clone(),
                bisect: args.bisect,
                window: args.window,
                port: args.port,
                disk_write_mb_s,
                keep: args.keep,
            };
            Some(headroom::run(
                &plan, &recorder, &sample, args.span, &scratch,
            )?)
        };
        anyhow::Ok(Report {
            cores: std::thread::available_parallelism().map_or(0, |n| n.get()),
            loadavg_before: loadavg_before.clone(),
            loadavg_after_soak,
            loadavg_after: watch::loadavg(),
            disk_write_mb_s,
            soak,
            headroom,
        })
    })();
    let report = match outcome {
        Ok(report) => report,
        Err(e) => {
            scratch.keep();
            return Err(e);
        }
    };
    print(&report);
    if let Some(path) = &args.json {
        std::fs::write(path, serde_json::to_vec_pretty(&report)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(ExitCode::SUCCESS)
}

fn print(report: &Report) {
    println!(
        "{} cores; load average (1, 5, 15 min) {} before, {} after the soak, {} at the end; the \
         disk writes {:.0} MB/s sequentially (anchor: {DISK_ANCHOR_MIB} MiB, synced).",
        report.cores,
        report.loadavg_before,
        report.loadavg_after_soak.as_deref().unwrap_or("—"),
        report.loadavg_after,
        report.disk_write_mb_s
    );
    if let Some(soak) = &report.soak {
        print_soak(soak);
    }
    if let Some(headroom) = &report.headroom {
        print_headroom(headroom);
    }
}

fn print_soak(soak: &soak::Soak) {
    println!();
    println!(
        "Soak: {}, {:.0} s recorded.",
        soak.flow.display(),
        soak.seconds
    );
    println!();
    println!("| input | type | rate (Hz) | nominal (Hz) | received | written | lost | dropped |");
    println!("|---|---|---|---|---|---|---|---|");
    for (name, i) in &soak.inputs {
        let nominal = NOMINAL_HZ
            .iter()
            .find(|(t, _)| *t == i.r#type)
            .map_or("—".to_owned(), |(_, hz)| format!("{hz:.0}"));
        println!(
            "| {name} | {} | {:.1} | {nominal} | {} | {} | {} | {} |",
            i.r#type, i.rate_hz, i.received, i.written, i.lost, i.dropped
        );
    }
    let r = &soak.recorder;
    println!();
    println!(
        "Recorder: {:.1} % of one core (loop {:.1} %, writer with zstd workers {:.1} %), {:.2} MB/s written, \
         {:.0} messages/s; {:.0} MB in {} files, {} episodes; {} undecodable; manifest complete: \
         {}. Zero loss: {}.",
        r.cpu_pct,
        r.main_pct,
        r.writer_pct,
        r.bytes_per_s / 1e6,
        soak.messages_per_s,
        soak.bytes as f64 / 1e6,
        soak.files,
        soak.episodes,
        soak.undecodable,
        soak.complete,
        crate::stats::mark(soak.zero_loss)
    );
}

fn print_headroom(h: &headroom::Headroom) {
    println!();
    println!(
        "Headroom: {:.1} s of {} replayed at k × its pace ({} channels; 1× = {:.0} messages/s, \
         {:.2} MB/s of recorded JSON).",
        h.span_s,
        h.sample_file.display(),
        h.channels.len(),
        h.nominal_messages_per_s,
        h.nominal_bytes_per_s / 1e6
    );
    println!();
    let streams: Vec<&str> = h.of_nominal.keys().map(String::as_str).collect();
    let of_nominal: Vec<String> = h
        .of_nominal
        .iter()
        .map(|(t, r)| {
            let hz = NOMINAL_HZ
                .iter()
                .find(|(n, _)| n == t)
                .map_or(0.0, |(_, hz)| *hz);
            format!("{t} {:.1} Hz", r * hz)
        })
        .collect();
    println!(
        "At 1× the replay carries {} (nominal: 30 Hz camera, 100 Hz IMU, 50 Hz control).",
        of_nominal.join(", ")
    );
    println!();
    println!(
        "| k | achieved | × nominal ({}) | messages/s | written MB/s | recorder CPU % (loop / writer) | load CPU % | published | written | lost | dropped | unseen | zero loss | load average |",
        streams.join(" / ")
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for s in &h.steps {
        let multiples: Vec<String> = h
            .of_nominal
            .values()
            .map(|r| format!("{:.1}", s.achieved * r))
            .collect();
        println!(
            "| {} | {:.2} | {} | {:.0} | {:.1} | {:.0} ({:.0} / {:.0}) | {:.0} | {} | {} | {} | {} | {} | {} | {} |",
            s.factor,
            s.achieved,
            multiples.join(" / "),
            s.published as f64 / s.seconds.max(1e-9),
            s.recorder.bytes_per_s / 1e6,
            s.recorder.cpu_pct,
            s.recorder.main_pct,
            s.recorder.writer_pct,
            s.load_cpu_pct,
            s.published,
            s.written,
            s.lost,
            s.dropped,
            s.unseen,
            crate::stats::mark(s.zero_loss),
            s.loadavg
        );
    }
    println!();
    match (h.highest_zero_loss, h.highest_zero_loss_nominal) {
        (Some(k), Some(nominal)) => println!(
            "Highest multiple recorded with zero loss: {k:.2}× the recorded flow, {nominal:.2}× \
             the nominal flow on its slowest stream (goal ≥ {GOAL}×: {}).",
            // As printed: the rates at 1× are measured, 29.98 Hz is the 30 Hz camera.
            crate::stats::mark((nominal * 100.0).round() / 100.0 >= GOAL)
        ),
        (Some(k), None) => println!(
            "Highest multiple recorded with zero loss: {k:.2}× the recorded flow (it has none of \
             the nominal streams)."
        ),
        _ => println!("Nothing was recorded without loss, not even 1×."),
    }
    match (&h.first_loss, &h.cause) {
        (Some(k), Some(cause)) => println!("At {k}×: {cause}."),
        _ => println!("No multiple tried lost anything: try higher --factors."),
    }
}

/// `600`, `600s`, `10m`, `1.5h`: a duration.
fn parse_duration(text: &str) -> Result<Duration, String> {
    let text = text.trim();
    let (number, unit) = match text.find(|c: char| c.is_ascii_alphabetic()) {
        Some(at) => text.split_at(at),
        None => (text, "s"),
    };
    let scale = match unit {
        "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        other => {
            return Err(format!(
                "unknown unit '{other}': use s, m or h (e.g. 20s, 10m)"
            ))
        }
    };
    let value: f64 = number
        .trim()
        .parse()
        .map_err(|_| format!("'{text}' is not a duration (e.g. 20s, 10m, 600)"))?;
    Duration::try_from_secs_f64(value * scale)
        .map_err(|_| format!("'{text}': a duration must be zero or positive"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_with_and_without_units() {
        assert_eq!(parse_duration("600"), Ok(Duration::from_secs(600)));
        assert_eq!(parse_duration("20s"), Ok(Duration::from_secs(20)));
        assert_eq!(parse_duration("10m"), Ok(Duration::from_secs(600)));
        assert_eq!(parse_duration("1.5h"), Ok(Duration::from_secs(5400)));
        assert_eq!(parse_duration("0"), Ok(Duration::ZERO));
        assert!(parse_duration("10d").unwrap_err().contains("unit"));
        assert!(parse_duration("ten").is_err());
        assert!(parse_duration("-5s").is_err());
    }
}
