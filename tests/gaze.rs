//! Gaze end to end (docs/devices/gaze.md): an eye tracker's samples through the `gaze` source and
//! the `gaze_filter` into a recording, read back by the independent Python `mcap` package
//! (tests/python/gaze_check.py) and set beside the truth.
//!
//! - A real LSL outlet (pylsl, loopback only, 120 Hz, a seeded trace of known fixations,
//!   saccades and blinks) → `gaze` (Python, `lsl:`) → `gaze_filter` → recorder: every sample
//!   arrives, in order, valid exactly where the outlet's was; blinks invalid; most fixation
//!   samples found.
//! - The scripted pilot's gaze (the expert flying the sim, `gaze_hz: 120`) → `gaze_filter`,
//!   its truth recorded beside: most of its fixation samples found (95–97 %), every blink
//!   rejected.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{path::Path, process::Command, time::Duration};

use hitl_flow_e2e::{events::FlowEvent, events::UpEvents, process::Collected, *};
use serde_json::Value;

/// The check script's summary of a run directory.
fn check(run_dir: &Path, raw: &str, filtered: &str, truth: (&str, &str)) -> Value {
    let out = Command::new(python())
        .arg(repo().join("tests/python/gaze_check.py"))
        .arg(run_dir)
        .args(["--raw", raw, "--filtered", filtered, truth.0, truth.1])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", output_text(&out));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", output_text(&out)))
}

fn count(summary: &Value, truth: &str, got: &str) -> u64 {
    summary["confusion"][truth][got].as_u64().unwrap_or(0)
}

fn total(summary: &Value, truth: &str) -> u64 {
    summary["confusion"][truth]
        .as_object()
        .map_or(0, |labels| labels.values().filter_map(Value::as_u64).sum())
}

#[test]
fn lsl_gaze_arrives_whole_in_order_and_labelled() {
    let dir = temp_dir("gaze-lsl");
    let stream = format!("hitl-test-{}", std::process::id());
    let flow = write(
        &dir,
        "gaze.yaml",
        &format!(
            r#"
name: gaze-lsl
operators:
  gaze:
    run: [{python}, {repo}/operators/gaze/gaze.py]
    outputs: {{ raw: Gaze }}
    params: {{ source: "lsl:{stream}", lsl_config: {repo}/configs/lsl/loopback.cfg }}
  gaze_filter:
    op: gaze_filter
    inputs: {{ raw: gaze/raw }}
  recorder:
    op: recorder
    inputs: {{ raw: gaze/raw, filtered: gaze_filter/gaze }}
    params: {{ dir: runs }}
"#,
            python = python().display(),
            repo = repo().display(),
        ),
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--timeout", "120"]);
    up.wait(
        "the recorder ready",
        Duration::from_secs(60),
        |e| matches!(e, FlowEvent::OperatorReady { operator } if operator == "recorder"),
    );
    let truth = dir.join("truth.csv");
    let mut outlet = Collected::spawn(
        Command::new(python())
            .arg(repo().join("tests/python/lsl_gaze_outlet.py"))
            .args(["--name", &stream, "--duration", "8", "--channels", "3"])
            .arg("--truth")
            .arg(&truth)
            .env("LSLAPICFG", repo().join("configs/lsl/loopback.cfg")),
        "outlet",
    );
    outlet.wait_for("pushed 960 samples", Duration::from_secs(60));
    up.signal(libc::SIGINT);
    assert!(
        up.wait_exit(Duration::from_secs(60)).success(),
        "{}",
        up.output()
    );

    let summary = check(
        &dir.join("runs"),
        "gaze/raw",
        "gaze_filter/gaze",
        ("--truth-csv", truth.to_str().unwrap()),
    );
    println!("{summary}");
    assert_eq!(summary["truth"], 960, "{summary}");
    assert_eq!(
        summary["raw"], 960,
        "every pushed sample arrives: {summary}"
    );
    assert_eq!(summary["validity_matches"], 960, "{summary}");
    assert_eq!(summary["filtered"], 960, "one label per sample: {summary}");
    assert_eq!(summary["same_order"], true, "{summary}");
    let blinks = total(&summary, "invalid");
    assert!(blinks > 0, "the seeded trace has blinks: {summary}");
    assert_eq!(count(&summary, "invalid", "invalid"), blinks, "{summary}");
    let fixation = total(&summary, "fixation");
    let found = count(&summary, "fixation", "fixation");
    assert!(
        found * 100 >= fixation * 90,
        "{found} of {fixation} fixation samples: {summary}"
    );
    assert_eq!(count(&summary, "saccade", "fixation"), 0, "{summary}");
}

#[test]
fn the_filter_finds_the_scripted_pilots_fixations_and_rejects_every_blink() {
    let dir = temp_dir("gaze-scripted");
    let more = "  gaze_filter:
    op: gaze_filter
    inputs: { raw: expert/gaze }
  recorder:
    op: recorder
    inputs: { raw: expert/gaze, truth: expert/gaze_truth, filtered: gaze_filter/gaze }
    params: { dir: runs }
";
    let flow = expert_flight("gaze-scripted", "spawn_set: eval, seed: 3", more).replace(
        "    inputs: { pose: sim/pose, target: sim/target, episode: arbiter/episode }\n",
        "    inputs: { pose: sim/pose, target: sim/target, episode: arbiter/episode }\n    params: { gaze_hz: 120, blink_rate_hz: 0.5 }\n",
    );
    assert!(
        flow.contains("gaze_hz"),
        "the expert's block changed: {flow}"
    );
    let file = write(&dir, "flow.yaml", &flow);
    let mut up = UpEvents::start(&[
        "up",
        file.to_str().unwrap(),
        "--episodes",
        "2",
        "--timeout",
        "120",
    ]);
    assert!(
        up.wait_exit(Duration::from_secs(180)).success(),
        "{}",
        up.output()
    );

    let summary = check(
        &dir.join("runs"),
        "expert/gaze",
        "gaze_filter/gaze",
        ("--truth-topic", "expert/gaze_truth"),
    );
    println!("{summary}");
    let raw = summary["raw"].as_u64().unwrap();
    assert!(raw > 600, "seconds of gaze at 120 Hz: {summary}");
    assert_eq!(summary["truth"], raw, "{summary}");
    assert_eq!(summary["same_order"], true, "{summary}");
    let blinks = total(&summary, "invalid");
    assert!(blinks > 0, "blinks at 0.5 per second: {summary}");
    assert_eq!(count(&summary, "invalid", "invalid"), blinks, "{summary}");
    let fixation = total(&summary, "fixation");
    let found = count(&summary, "fixation", "fixation");
    // docs/benchmarks.md measures 95–97 % over runs; below 93 % is a change in the filter or
    // the script, not scheduling.
    assert!(
        found * 100 >= fixation * 93,
        "{found} of {fixation} fixation samples: {summary}"
    );
}

/// The `gaze` operator alone into a recorder, from `source` (extra params `more`).
fn source_flow(name: &str, source: &str, more: &str) -> String {
    format!(
        r#"
name: {name}
operators:
  gaze:
    run: [{python}, {repo}/operators/gaze/gaze.py]
    outputs: {{ raw: Gaze }}
    params: {{ source: "{source}"{more} }}
  recorder:
    op: recorder
    inputs: {{ raw: gaze/raw }}
    params: {{ dir: runs }}
"#,
        python = python().display(),
        repo = repo().display(),
    )
}

/// A CSV trace plays to its end: every row a sample, in order, the invalid ones invalid; the end
/// is one line and exit 0. A file that is not there is one ERROR line naming it, and exit 1.
#[test]
fn a_csv_trace_plays_to_its_end_and_a_missing_one_is_one_error() {
    let dir = temp_dir("gaze-csv");
    let mut csv = String::from("t_s,x,y,valid\n");
    for i in 0..240 {
        let valid = !(100..130).contains(&i);
        csv.push_str(&format!(
            "{:.4},{},0.5,{}\n",
            f64::from(i) / 120.0,
            0.25 + f64::from(i % 2) * 0.001,
            u8::from(valid)
        ));
    }
    std::fs::write(dir.join("trace.csv"), csv).unwrap();
    let flow = write(
        &dir,
        "csv.yaml",
        &source_flow("gaze-csv", "file:trace.csv", ", pace: false"),
    );
    let (status, output) = run_until(&flow, "gaze");
    assert!(status.success(), "{output}");
    assert!(
        output.contains("end of file:trace.csv after 240 samples"),
        "{output}"
    );
    let out = Command::new(python())
        .arg(repo().join("tests/python/gaze_check.py"))
        .arg(dir.join("runs"))
        .args(["--raw", "gaze/raw"])
        .output()
        .unwrap();
    let summary: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", output_text(&out)));
    assert_eq!(summary["raw"], 240, "{summary}");
    assert_eq!(summary["raw_valid"], 210, "{summary}");

    let missing = write(
        &dir,
        "missing.yaml",
        &source_flow("gaze-missing", "file:nope.csv", ""),
    );
    let (status, output) = run_until(&missing, "gaze");
    assert!(!status.success(), "{output}");
    let errors: Vec<&str> = output
        .lines()
        .filter(|l| l.contains("ERROR") && l.contains("gaze"))
        .collect();
    assert!(
        errors.iter().any(|l| l.contains("file:nope.csv")),
        "{output}"
    );
}

/// Pupil Core through Pupil Remote (tests/python/pupil_mock.py speaks its REQ and SUB protocol):
/// every datum a sample, its y flipped to the image's top-left origin.
#[test]
fn pupil_gaze_arrives_whole_and_upright() {
    let dir = temp_dir("gaze-pupil");
    let port = free_port();
    let flow = write(
        &dir,
        "pupil.yaml",
        &source_flow("gaze-pupil", &format!("pupil:127.0.0.1:{port}"), ""),
    );
    let truth = dir.join("truth.csv");
    let mut pupil = Collected::spawn(
        Command::new(python())
            .arg(repo().join("tests/python/pupil_mock.py"))
            .args(["--port", &port.to_string(), "--duration", "4"])
            .arg("--truth")
            .arg(&truth),
        "pupil",
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--timeout", "120"]);
    pupil.wait_for("sent 480 datums", Duration::from_secs(60));
    up.signal(libc::SIGINT);
    assert!(
        up.wait_exit(Duration::from_secs(60)).success(),
        "{}",
        up.output()
    );
    let summary = check(
        &dir.join("runs"),
        "gaze/raw",
        "gaze_filter/none",
        ("--truth-csv", truth.to_str().unwrap()),
    );
    println!("{summary}");
    assert_eq!(summary["raw"], 480, "{summary}");
    assert_eq!(summary["validity_matches"], 480, "{summary}");
    assert_eq!(summary["y_flipped_right"], 480, "{summary}");
}
