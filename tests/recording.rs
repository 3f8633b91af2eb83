//! The recorder end to end: a simulated flight with the expert demonstrating, recorded with
//! `"**"`, then read back by the independent Python `mcap` package (tests/python/
//! recording_check.py): channels, schemas, message counts against the manifest, every seq, the
//! metadata and attachments — and a SIGKILLed recorder leaves a file readable up to its last
//! flush (at most about a second missing).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    path::{Path, PathBuf},
    process::Command,
    time::Duration,
};

use hitl_flow_e2e::{events::UpEvents, *};

/// The expert flies demonstrations; the policy runs beside it (so a model is attached); the
/// arbiter waits for the recorder's acknowledgement in Sleep.
fn recorded_flight(name: &str) -> String {
    format!(
        r#"
name: {name}
operators:
  sim:
    op: sim
    inputs: {{ command: arbiter/command, episode: arbiter/episode }}
    params: {{ world: {world}, command_timeout_s: 0.1, land_timeout_s: 3.0, seed: 3 }}
  apriltag:
    op: apriltag
    inputs: {{ image: sim/image }}
  policy:
    op: policy
    inputs: {{ features: apriltag/features }}
    params: {{ model: {model} }}
  expert:
    op: expert
    inputs: {{ pose: sim/pose, target: sim/target, episode: arbiter/episode }}
  task:
    op: task
    inputs: {{ episode: arbiter/episode, features: apriltag/features, state: sim/state }}
  arbiter:
    op: arbiter
    critical: true
    inputs: {{ human: expert/human, vehicle: sim/state, task: task/status, saved: recorder/saved }}
    params: {{ episode_kind: demonstration, auto_start_s: 0.5 }}
  recorder:
    op: recorder
    inputs: {{ all: "**" }}
    params: {{ dir: rec }}
"#,
        world = world().display(),
        model = model().display(),
    )
}

fn model() -> PathBuf {
    repo().join("policies/goto-tag.onnx")
}

/// The one run directory the recorder made under `dir/rec`.
fn run_dir(dir: &Path) -> PathBuf {
    let runs: Vec<PathBuf> = std::fs::read_dir(dir.join("rec"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    runs.into_iter().next().unwrap()
}

fn check(run: &Path, flow: &Path, extra: &[&str]) -> String {
    let output = Command::new(python())
        .arg(repo().join("tests/python/recording_check.py"))
        .arg(run)
        .arg(flow)
        .args(extra)
        .output()
        .unwrap();
    let text = output_text(&output);
    assert!(output.status.success(), "recording_check failed:\n{text}");
    eprintln!("{text}");
    text
}

#[test]
fn a_recorded_flight_reads_back_in_python_as_the_manifest_says() {
    let dir = temp_dir("recording");
    let flow = write(&dir, "flow.yaml", &recorded_flight("rec-flight"));
    let mut up = Running::start(&[
        "up",
        flow.to_str().unwrap(),
        "--episodes",
        "2",
        "--timeout",
        "200",
    ]);
    // Once the first episode is on disk, a model is hot-swapped in: from then on it flies, so
    // it travels inside the recording although the flow file names another.
    up.wait_for("saved (episode-", Duration::from_secs(120));
    let swapped = fixture_models(&dir).join("b.onnx");
    let load = Command::new(bin())
        .args(["policy", "load", "rec-flight/policy"])
        .arg(&swapped)
        .env("HITL_ROUTER_PORT", up.port.to_string())
        .output()
        .unwrap();
    assert!(load.status.success(), "{}", output_text(&load));
    let status = up.wait_exit(Duration::from_secs(230));
    assert!(status.success(), "{}", up.output());
    let model = model();
    check(
        &run_dir(&dir),
        &flow,
        &[
            "--episodes",
            "2",
            "--model",
            model.to_str().unwrap(),
            "--swapped",
            swapped.to_str().unwrap(),
        ],
    );
}

#[test]
fn a_killed_recorder_leaves_a_readable_file_missing_at_most_its_last_flush() {
    let dir = temp_dir("recording-killed");
    let flow = write(&dir, "flow.yaml", &recorded_flight("rec-killed"));
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--timeout", "120"]);
    let recorder = up.started("recorder", Duration::from_secs(30));
    // The recorder's own line: its run directory exists (no event says so).
    up.wait_line("recording ", Duration::from_secs(30));
    // Mid-episode, once the episode's file has been flushed a few times.
    let episode = wait_for_growth(&run_dir(&dir), Duration::from_secs(90));
    let kill_ns = now_ns();
    send_signal(recorder, libc::SIGKILL);
    wait_all_gone(&[recorder], Duration::from_secs(10));
    up.signal(libc::SIGINT);
    up.wait_exit(Duration::from_secs(60));
    let text = check(&run_dir(&dir), &flow, &["--killed", &kill_ns.to_string()]);
    assert!(
        text.contains(&episode),
        "{episode} not among the open files: {text}"
    );
}

/// A producer far faster than the recorder can encode, with a short writer queue: the producer
/// is never held back (it sends all its ticks and the flow ends when it does), and every tick
/// is in a file or counted — lost from seq gaps, or dropped because the writer was behind.
#[test]
fn a_writer_that_falls_behind_drops_and_counts_and_never_stalls_the_flow() {
    const TICKS: u64 = 20_000;
    let dir = temp_dir("recording-behind");
    let flow = write(
        &dir,
        "flow.yaml",
        &format!(
            r#"
name: rec-behind
operators:
  ticker: {{ op: ticker, params: {{ rate_hz: 20000, count: {TICKS}, payload_bytes: 2048 }} }}
  recorder:
    op: recorder
    inputs: {{ all: "**" }}
    params: {{ dir: rec, queue: 16, zstd_level: 19 }}
"#
        ),
    );
    let mut up = Running::start(&["up", flow.to_str().unwrap(), "--until", "ticker"]);
    let status = up.wait_exit(Duration::from_secs(150));
    assert!(status.success(), "{}", up.output());
    let text = check(&run_dir(&dir), &flow, &[]);
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run_dir(&dir).join("manifest.json")).unwrap())
            .unwrap();
    let tick = &manifest["inputs"]["ticker/tick"];
    let count = |field: &str| tick[field].as_u64().unwrap();
    assert_eq!(count("first_seq"), 0, "{tick}");
    assert_eq!(count("received") + count("lost"), TICKS, "{tick}");
    assert!(count("dropped") > 0, "the writer never fell behind: {tick}");
    eprintln!("{text}");
}

fn now_ns() -> u64 {
    let since_epoch = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap();
    u64::try_from(since_epoch.as_nanos()).unwrap()
}
