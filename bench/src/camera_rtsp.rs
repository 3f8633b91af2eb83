//! `hitl-bench camera --rtsp`: a live RTSP stream through the camera operator, its server
//! restarted half way.
//!
//! gst-rtsp-server on 127.0.0.1 (tests/python/camera_fixture.py, MJPEG over RTP, 30 fps) draws
//! into each frame its number and the wall-clock time it was made; the flow is the `camera`
//! (`rtsp://`, mono8) and the probe. Half way the server is killed and started again, numbering
//! from 10000. From the frames: the rate before and after, server → topic latency (the frame's
//! making time → its arrival at the probe: the encoder, RTP, FFmpeg's depacketising and
//! decoding, the camera and a Zenoh hop), frames lost (gaps in the numbers, the restart's own
//! gap left out) and how long after the new server serves the first of its frames arrives.

use std::{
    io::{BufRead, BufReader},
    path::Path,
    process::{Child, Command, ExitCode, Stdio},
    time::{Duration, Instant},
};

use anyhow::Context;
use hitl_sdk::{now_ns, InputMode};
use serde_json::json;

use crate::{
    camera::{Args, ProbeReport, Seen},
    cpu::{cpu_ticks, share},
    flows::{self, Scratch, Up},
    stats::{mark, Summary},
};

const PROBE: &str = "camera_probe";
/// Frames of the restarted server are numbered from here.
const RESTART_FROM: u32 = 10_000;
/// The budgets (issue's table): rate, server → topic p99, CPU, back after a restart.
const BUDGET_FPS: f64 = 29.0;
const BUDGET_P99_MS: f64 = 200.0;
const BUDGET_CPU: f64 = 0.40;
const BUDGET_BACK_S: f64 = 5.0;
/// How long after a server's first frame its start-up burst is over.
const SETTLE_NS: u64 = 3_000_000_000;

/// The server, once it says it serves.
fn server(python: &Path, fixture: &Path, port: u16, start: u32) -> anyhow::Result<Child> {
    let mut child = Command::new(python)
        .arg(fixture)
        .args([
            "rtsp",
            "--port",
            &port.to_string(),
            "--fps",
            "30",
            "--stamp",
        ])
        .args(["--start", &start.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .context("cannot start the RTSP server")?;
    let out = child.stdout.take().context("the server's stdout")?;
    let serving = BufReader::new(out)
        .lines()
        .any(|l| l.is_ok_and(|l| l.contains("\"serving\"")));
    anyhow::ensure!(serving, "the RTSP server never served");
    Ok(child)
}

fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

pub fn run(args: &Args, fixture: &Path) -> anyhow::Result<ExitCode> {
    let rtsp_port = free_port()?;
    let mut scratch = Scratch::new("camera-rtsp")?;
    if args.keep {
        scratch.keep();
    }
    let report_path = scratch.path("camera.json");
    let flow = json!({
        "name": "bench-camera-rtsp",
        "operators": {
            "camera": {
                "op": "camera",
                "params": {
                    "source": format!("rtsp://127.0.0.1:{rtsp_port}/live"),
                    "encoding": "mono8",
                    "open_timeout_s": 3,
                    "read_timeout_s": 2,
                },
            },
            PROBE: {
                "run": [
                    crate::exe::bench()?.display().to_string(),
                    "camera-probe",
                    "--report", report_path.display().to_string(),
                    "--seconds", args.seconds.to_string(),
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
    eprintln!(
        "{} s of a 30 fps RTSP stream through the camera, its server restarted half way…",
        args.seconds
    );
    let mut first = server(&args.gst_python, fixture, rtsp_port, 0)?;
    let measured = (|| {
        let budget = Duration::try_from_secs_f64(args.seconds)? + Duration::from_secs(120);
        let mut up = Up::start(&file, args.port, PROBE, budget)?;
        let pid = up.pid_of("camera", Duration::from_secs(60))?;
        let start = (cpu_ticks(pid), Instant::now());
        let mut last = start;
        let half = Duration::try_from_secs_f64(args.seconds / 2.0)?;
        let mut second: Option<(Child, u64)> = None;
        let deadline = Instant::now() + budget;
        while !report_path.exists() && Instant::now() < deadline && up.exited()?.is_none() {
            std::thread::sleep(Duration::from_millis(500));
            if let Some(ticks) = cpu_ticks(pid) {
                last = (Some(ticks), Instant::now());
            }
            if second.is_none() && start.1.elapsed() >= half {
                let _ = first.kill();
                let _ = first.wait();
                let child = server(&args.gst_python, fixture, rtsp_port, RESTART_FROM)?;
                second = Some((child, now_ns()));
            }
        }
        let cpu = share(start.0, last.0, last.1.duration_since(start.1));
        let report: ProbeReport =
            flows::wait_report(&mut up, &report_path, Duration::from_secs(60))?;
        up.wait(Duration::from_secs(60))?;
        let (mut child, restarted_ns) = second.context("the run ended before the restart")?;
        let _ = child.kill();
        let _ = child.wait();
        anyhow::Ok((report, cpu, restarted_ns))
    })();
    let _ = first.kill();
    let (report, cpu, restarted_ns) = match measured {
        Ok(measured) => measured,
        Err(e) => {
            scratch.keep();
            return Err(e);
        }
    };
    print_table(&report, cpu, restarted_ns);
    Ok(ExitCode::SUCCESS)
}

/// Frames missing between consecutive numbers.
fn gaps(frames: &[&Seen]) -> u64 {
    frames
        .windows(2)
        .map(|w| u64::from(w[1].number.saturating_sub(w[0].number).saturating_sub(1)))
        .sum()
}

fn rate(frames: &[&Seen]) -> f64 {
    match (frames.first(), frames.last()) {
        (Some(a), Some(b)) if b.arrived_ns > a.arrived_ns => {
            (frames.len() - 1) as f64 / ((b.arrived_ns - a.arrived_ns) as f64 / 1e9)
        }
        _ => 0.0,
    }
}

fn print_table(report: &ProbeReport, cpu: Option<f64>, restarted_ns: u64) {
    let (before, after): (Vec<&Seen>, Vec<&Seen>) =
        report.frames.iter().partition(|s| s.number < RESTART_FROM);
    let latency_of = |frames: &mut dyn Iterator<Item = &&Seen>| {
        Summary::of(
            &frames
                .filter(|s| s.made_ms > 0)
                .map(|s| (s.arrived_ns as f64 / 1e6) - s.made_ms as f64)
                .collect::<Vec<_>>(),
        )
    };
    let latency = latency_of(&mut before.iter().chain(&after));
    // A server's first frames were made while its pipeline started (RTSP's PLAY, the
    // payloader's preroll) and are sent in a burst: the steady state begins a while after.
    let settled = |frames: &[&Seen]| -> Vec<Seen> {
        let first = frames.first().map_or(0, |s| s.arrived_ns);
        frames
            .iter()
            .filter(|s| s.arrived_ns >= first + SETTLE_NS)
            .map(|s| **s)
            .collect()
    };
    let steady: Vec<Seen> = settled(&before)
        .into_iter()
        .chain(settled(&after))
        .collect();
    let steady_refs: Vec<&Seen> = steady.iter().collect();
    let steady_latency = latency_of(&mut steady_refs.iter());
    let back_s = after
        .first()
        .map(|s| s.arrived_ns.saturating_sub(restarted_ns) as f64 / 1e9);
    let (fps_before, fps_after) = (rate(&before), rate(&after));
    let lost = gaps(&before) + gaps(&after);
    let in_order = before.windows(2).all(|w| w[0].number < w[1].number)
        && after.windows(2).all(|w| w[0].number < w[1].number);
    let cpu_text = cpu.map_or("—".into(), |c| format!("{:.1} %", 100.0 * c));
    let back_text = back_s.map_or("never".into(), |s| format!("{s:.2} s"));
    println!("| path | frames | rate (fps) | p50 (ms) | p99 (ms) | max (ms) | CPU (1 core) |");
    println!("|---|---|---|---|---|---|---|");
    println!(
        "| server (frame made) → `camera/image`, RTSP loopback | {} | {fps_before:.2} before, {fps_after:.2} after | {:.1} | {:.1} | {:.1} | {cpu_text} |",
        report.frames.len(),
        latency.p50,
        latency.p99,
        latency.max
    );
    println!(
        "| … leaving out each server's first {} s (its start-up burst) | {} | — | {:.1} | {:.1} | {:.1} | — |",
        SETTLE_NS / 1_000_000_000,
        steady.len(),
        steady_latency.p50,
        steady_latency.p99,
        steady_latency.max
    );
    println!();
    println!(
        "{} frames before the restart, {} after, {lost} lost besides the restart's gap, {}; \
         the first frame of the new server {back_text} after it served. Budgets: ≥ {BUDGET_FPS} fps: \
         {} ; server → topic p99 ≤ {BUDGET_P99_MS} ms (steady): {:.1} ms {}; CPU ≤ {:.0} %: {cpu_text} {}; \
         back ≤ {BUDGET_BACK_S} s: {}.",
        before.len(),
        after.len(),
        if in_order { "in order" } else { "OUT OF ORDER" },
        mark(fps_before >= BUDGET_FPS && fps_after >= BUDGET_FPS),
        steady_latency.p99,
        mark(steady_latency.p99 <= BUDGET_P99_MS),
        BUDGET_CPU * 100.0,
        mark(cpu.is_some_and(|c| c <= BUDGET_CPU)),
        mark(back_s.is_some_and(|s| s <= BUDGET_BACK_S))
    );
}
