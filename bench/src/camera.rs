//! `hitl-bench camera`: a video file through the camera operator, against OpenCV itself.
//!
//! GStreamer writes a 640×480 MJPG AVI at 30 fps whose frames carry their number in their
//! pixels (tests/python/camera_fixture.py); the flow is the `camera` operator (`file:`, mono8)
//! and the probe (this executable). The probe reads each frame's number, its grab stamp, the
//! camera's publish time (its hop in the chain) and its own arrival time, so rate, grab →
//! publish, grab → topic, order and loss all come from the frames. Beside it, the anchor: the
//! same file decoded and made grey by OpenCV's Python binding in a plain loop, unpaced — what a
//! frame costs before any flow, and so the least CPU a 30 fps camera can use. The camera's CPU
//! is its process's own, from /proc, sampled while it runs.

use std::{
    path::{Path, PathBuf},
    process::{Command, ExitCode},
    time::{Duration, Instant},
};

use anyhow::Context;
use hitl_schemas::{Image, ImageEncoding};
use hitl_sdk::{now_ns, InputMode, Node};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::{
    cpu::{cpu_ticks, share},
    flows::{self, Scratch, Up},
    stats::{mark, Summary},
};

const PROBE: &str = "camera_probe";
const FPS: f64 = 30.0;
/// The budgets (issue's table): rate, grab → publish p99, CPU, drops.
const BUDGET_FPS: f64 = 0.3;
const BUDGET_PUBLISH_P99_MS: f64 = 10.0;
const BUDGET_CPU: f64 = 0.25;

/// A 640×480 mono8 video file through the camera operator, against OpenCV's own decode.
///
/// Runs from the repository root with a `hitl-flow` built with `--features camera`. Prints the
/// delivered rate, grab → publish and grab → topic p50/p99/max, frames lost or out of order, and
/// the camera's CPU beside OpenCV's decode cost alone.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Seconds of video at 30 fps (the issue's table: 300).
    #[arg(long, default_value_t = 60.0)]
    pub(crate) seconds: f64,
    /// Debian's python3 with GStreamer's bindings, for the fixture (scripts/setup installs them).
    #[arg(long, default_value = "/usr/bin/python3")]
    pub(crate) gst_python: PathBuf,
    /// The Python with OpenCV (the project's .venv), for the anchor.
    #[arg(long, default_value = ".venv/bin/python")]
    pub(crate) python: PathBuf,
    /// Router port for the flow.
    #[arg(long, default_value_t = 7467)]
    pub(crate) port: u16,
    /// Keep the generated video, flow, report and logs.
    #[arg(long)]
    pub(crate) keep: bool,
    /// An RTSP stream from gst-rtsp-server on 127.0.0.1 instead of a file, its server restarted
    /// half way: rate, server → topic latency (the frame's making time is in its pixels), frames
    /// lost, and how long the camera takes to be back.
    #[arg(long)]
    pub(crate) rtsp: bool,
}

#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    #[arg(long)]
    report: PathBuf,
    /// Frames to expect: the probe ends once it has them, or 5 s after the last.
    #[arg(long)]
    frames: Option<u64>,
    /// Or: seconds from the first frame (a stream), ending only 15 s after the last.
    #[arg(long)]
    seconds: Option<f64>,
}

/// One frame as the probe saw it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub(crate) struct Seen {
    pub number: u32,
    /// When the server made it (ms since the epoch, from its pixels; 0 for a file).
    pub made_ms: u64,
    pub stamp_ns: u64,
    pub sent_ns: u64,
    pub arrived_ns: u64,
}

#[derive(Debug, Default, Serialize, Deserialize)]
pub(crate) struct ProbeReport {
    pub frames: Vec<Seen>,
}

/// OpenCV's Python binding decoding the same file to grey, unpaced.
const ANCHOR: &str = r#"
import json, sys, time, cv2
capture = cv2.VideoCapture(sys.argv[1], cv2.CAP_FFMPEG)
frames, start = 0, time.process_time()
while True:
    ok, frame = capture.read()
    if not ok:
        break
    grey = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    frames += 1
cpu = time.process_time() - start
print(json.dumps({"frames": frames, "cpu_ms_per_frame": 1e3 * cpu / max(frames, 1)}))
"#;

#[derive(Debug, Deserialize)]
struct Anchor {
    frames: u64,
    cpu_ms_per_frame: f64,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-flow --features camera -p hitl-bench` and run `target/release/hitl-bench camera`.");
    }
    anyhow::ensure!(
        args.seconds >= 1.0 && args.seconds <= 3600.0,
        "--seconds must be in [1, 3600]"
    );
    let repo = std::env::current_dir()?;
    let fixture = repo.join("tests/python/camera_fixture.py");
    for file in [&fixture, &args.python, &args.gst_python] {
        anyhow::ensure!(
            file.exists(),
            "{} not found: run hitl-bench camera from the repository root, after scripts/setup",
            file.display()
        );
    }
    require_camera_kind()?;
    if args.rtsp {
        return crate::camera_rtsp::run(&args, &fixture);
    }
    let frames = (args.seconds * FPS).round() as u64;
    let mut scratch = Scratch::new("camera")?;
    if args.keep {
        scratch.keep();
    }
    let video = scratch.path("counter.avi");
    eprintln!("writing {frames} frames of 640×480 video (GStreamer)…");
    let made = Command::new(&args.gst_python)
        .arg(&fixture)
        .args(["avi", &video.display().to_string()])
        .args(["--frames", &frames.to_string(), "--fps", "30"])
        .status()
        .context("cannot start the fixture script")?;
    anyhow::ensure!(made.success(), "the fixture script failed ({made})");
    let report_path = scratch.path("camera.json");
    let flow = json!({
        "name": "bench-camera",
        "operators": {
            "camera": {
                "op": "camera",
                "params": { "source": format!("file:{}", video.display()), "encoding": "mono8" },
            },
            PROBE: {
                "run": [
                    crate::exe::bench()?.display().to_string(),
                    "camera-probe",
                    "--report", report_path.display().to_string(),
                    "--frames", frames.to_string(),
                ],
                "inputs": {
                    "image": flows::input("camera/image", Some(InputMode::Every), Some(256)),
                },
            },
        },
    });
    let file = scratch.path("camera.yaml");
    flows::write(&file, &flow)?;
    let _router = hitl_launch::up::host_router(args.port)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .ok_or_else(|| anyhow::anyhow!("port {} is taken; pass --port", args.port))?;
    eprintln!("{} s of video through the camera…", args.seconds);
    let measured = (|| {
        let budget = Duration::try_from_secs_f64(args.seconds)? + Duration::from_secs(120);
        let mut up = Up::start(&file, args.port, PROBE, budget)?;
        let pid = up.pid_of("camera", Duration::from_secs(60))?;
        let cpu = sample_cpu(&mut up, pid, &report_path, budget)?;
        let report: ProbeReport =
            flows::wait_report(&mut up, &report_path, Duration::from_secs(60))?;
        up.wait(Duration::from_secs(60))?;
        anyhow::Ok((report, cpu))
    })();
    let (report, cpu) = match measured {
        Ok(measured) => measured,
        Err(e) => {
            scratch.keep();
            return Err(e);
        }
    };
    let anchor = anchor(&args.python, &video)?;
    print_table(frames, &report, cpu, &anchor);
    Ok(ExitCode::SUCCESS)
}

/// The flows run `hitl-flow`'s built-in kinds: this one must have the camera.
pub(crate) fn require_camera_kind() -> anyhow::Result<()> {
    let out = Command::new(crate::exe::hitl_flow()?)
        .args(["op", "--list"])
        .output()
        .context("cannot run `hitl-flow op --list`")?;
    let listed = String::from_utf8_lossy(&out.stdout);
    anyhow::ensure!(
        listed.lines().any(|l| l.starts_with("camera ")),
        "this hitl-flow has no camera: build it with `cargo build --release -p hitl-flow --features camera`"
    );
    Ok(())
}

/// The camera's CPU share while it runs: read every half second (it exits at the file's end,
/// and /proc forgets it), from its first reading to its last.
fn sample_cpu(
    up: &mut Up,
    pid: u32,
    report: &Path,
    timeout: Duration,
) -> anyhow::Result<Option<f64>> {
    let deadline = Instant::now() + timeout;
    let first = (cpu_ticks(pid), Instant::now());
    let mut last = first;
    while !report.exists() && Instant::now() < deadline && up.exited()?.is_none() {
        std::thread::sleep(Duration::from_millis(500));
        if let Some(ticks) = cpu_ticks(pid) {
            last = (Some(ticks), Instant::now());
        }
    }
    Ok(share(first.0, last.0, last.1.duration_since(first.1)))
}

fn anchor(python: &Path, video: &Path) -> anyhow::Result<Anchor> {
    let out = Command::new(python)
        .args(["-c", ANCHOR])
        .arg(video)
        .output()
        .context("cannot start the OpenCV anchor")?;
    anyhow::ensure!(
        out.status.success(),
        "the OpenCV anchor failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).context("the anchor's summary")
}

fn print_table(expected: u64, report: &ProbeReport, cpu: Option<f64>, anchor: &Anchor) {
    let frames = &report.frames;
    let ms = |f: &dyn Fn(&Seen) -> (u64, u64)| {
        Summary::of(
            &frames
                .iter()
                .map(|s| {
                    let (later, earlier) = f(s);
                    later.saturating_sub(earlier) as f64 / 1e6
                })
                .collect::<Vec<_>>(),
        )
    };
    let publish = ms(&|s| (s.sent_ns, s.stamp_ns));
    let topic = ms(&|s| (s.arrived_ns, s.stamp_ns));
    let intervals = Summary::of(
        &frames
            .windows(2)
            .map(|w| w[1].stamp_ns.saturating_sub(w[0].stamp_ns) as f64 / 1e6)
            .collect::<Vec<_>>(),
    );
    let span_s = match (frames.first(), frames.last()) {
        (Some(a), Some(b)) if b.stamp_ns > a.stamp_ns => (b.stamp_ns - a.stamp_ns) as f64 / 1e9,
        _ => 0.0,
    };
    let fps = if span_s > 0.0 {
        (frames.len() - 1) as f64 / span_s
    } else {
        0.0
    };
    let in_order = frames.windows(2).all(|w| w[0].number < w[1].number);
    let lost = expected.saturating_sub(frames.len() as u64);
    let floor = anchor.cpu_ms_per_frame * FPS / 1e3;
    let cpu_text = cpu.map_or("—".into(), |c| format!("{:.1} %", 100.0 * c));
    println!("| path | frames | rate (fps) | p50 (ms) | p99 (ms) | max (ms) | CPU (1 core) |");
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| anchor: OpenCV (Python) decode + grey, unpaced | {} | — | — | — | — | {:.1} % at 30 fps ({:.2} ms a frame) |",
        anchor.frames,
        100.0 * floor,
        anchor.cpu_ms_per_frame
    );
    println!(
        "| grab → publish (convert, send; a file's grab is its paced time) | {} | {fps:.2} | {:.2} | {:.2} | {:.2} | {cpu_text} |",
        publish.count, publish.p50, publish.p99, publish.max
    );
    println!(
        "| grab → `camera/image` at the probe | {} | — | {:.2} | {:.2} | {:.2} | — |",
        topic.count, topic.p50, topic.p99, topic.max
    );
    println!(
        "| frame interval (grab stamps) | — | — | {:.2} | {:.2} | {:.2} | — |",
        intervals.p50, intervals.p99, intervals.max
    );
    println!();
    println!(
        "{expected} frames in the file; {} delivered, {lost} lost, {}. Budgets: 30.0 ± {BUDGET_FPS} fps: \
         {fps:.2} {}; grab → publish p99 ≤ {BUDGET_PUBLISH_P99_MS} ms: {:.2} ms {}; CPU ≤ {:.0} %: \
         {cpu_text} {} ({:.1}× OpenCV's decode alone); 0 dropped: {}.",
        frames.len(),
        if in_order { "in order" } else { "OUT OF ORDER" },
        mark((fps - FPS).abs() <= BUDGET_FPS),
        publish.p99,
        mark(publish.p99 <= BUDGET_PUBLISH_P99_MS),
        BUDGET_CPU * 100.0,
        mark(cpu.is_some_and(|c| c <= BUDGET_CPU)),
        cpu.unwrap_or(0.0) / floor.max(1e-6),
        mark(lost == 0 && in_order)
    );
}

/// The 16-bit word the fixture drew in row `row` of 40-pixel blocks (tests/python/camera_fixture.py).
fn word(image: &Image, row: usize) -> Option<u64> {
    if image.encoding != ImageEncoding::Mono8 || image.width < 640 || image.height < 160 {
        return None;
    }
    let w = image.width as usize;
    let y = 40 * row + 20;
    Some((0..16).fold(0, |word, bit| {
        let value = image.data.get(y * w + 20 + 40 * bit).copied().unwrap_or(0);
        (word << 1) | u64::from(value > 127)
    }))
}

/// The frame's number (its top row).
fn frame_number(image: &Image) -> u32 {
    word(image, 0).map_or(u32::MAX, |w| w as u32)
}

/// When the server made the frame, ms since the epoch (`--stamp`: the next three rows).
fn made_ms(image: &Image) -> u64 {
    match (word(image, 1), word(image, 2), word(image, 3)) {
        (Some(a), Some(b), Some(c)) => (a << 32) | (b << 16) | c,
        _ => 0,
    }
}

/// The probe: every frame's number and times, until all came or none for 5 s.
pub fn probe(args: ProbeArgs) -> anyhow::Result<ExitCode> {
    let node = Node::from_env()?;
    let mut input = node.input::<Image>("image")?;
    let mut report = ProbeReport::default();
    let mut last = Instant::now();
    let mut first: Option<Instant> = None;
    let first_deadline = Instant::now() + Duration::from_secs(180);
    let quiet_after = Duration::from_secs(if args.seconds.is_some() { 15 } else { 5 });
    let span = args
        .seconds
        .and_then(|s| Duration::try_from_secs_f64(s).ok());
    while node.is_running() && args.frames.is_none_or(|n| (report.frames.len() as u64) < n) {
        let quiet = if report.frames.is_empty() {
            Instant::now() >= first_deadline
        } else {
            last.elapsed() >= quiet_after
        };
        let done = first
            .zip(span)
            .is_some_and(|(first, span)| first.elapsed() >= span);
        if quiet || done {
            break;
        }
        let Some(image) = input.recv_timeout(Duration::from_millis(100))? else {
            continue;
        };
        last = Instant::now();
        first.get_or_insert(last);
        report.frames.push(Seen {
            number: frame_number(&image),
            made_ms: made_ms(&image),
            stamp_ns: image.header.stamp_ns,
            sent_ns: image.chain.hops.last().map_or(0, |h| h.sent_ns),
            arrived_ns: now_ns(),
        });
    }
    flows::write_report(&args.report, &report)?;
    Ok(ExitCode::SUCCESS)
}
