//! Replaying a recording: a real flight is recorded, then `hitl-flow play RUN --replace sim
//! --replace expert` replays the sim's and the expert's recorded outputs into the same flow
//! while the real AprilTag detector, task, arbiter and a recorder run live on them. The Python
//! `mcap` package (tests/python/replay_check.py) finds every recorded image in the new
//! recording, with the same pixels, and the detector's findings on them equal to the recorded
//! ones frame by frame. Bad input — an output the recording lacks or has as another type, an
//! empty directory, `--replace` of an operator not in the flow — is a clear error.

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

use hitl_flow_e2e::*;

const RECORDER: &str = "
  recorder:
    op: recorder
    inputs: { all: \"**\" }
    params: { dir: rec }
";

/// Run directories under `dir/rec`, sorted (by start time).
fn runs(dir: &Path) -> Vec<PathBuf> {
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir.join("rec"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    runs.sort();
    runs
}

fn hitl(args: &[&str]) -> (bool, String) {
    let output = Command::new(bin()).args(args).output().unwrap();
    (output.status.success(), output_text(&output))
}

#[test]
fn a_replayed_flight_gives_the_detector_the_same_images_and_it_finds_the_same_tags() {
    let dir = temp_dir("replay");
    let flow = write(
        &dir,
        "flow.yaml",
        &expert_flight("replay-src", "seed: 3", RECORDER),
    );
    let port = free_port();
    let mut up = Running::start_on(
        port,
        &[
            "up",
            flow.to_str().unwrap(),
            "--episodes",
            "1",
            "--timeout",
            "120",
        ],
    );
    assert!(
        up.wait_exit(Duration::from_secs(150)).success(),
        "{}",
        up.output()
    );
    let original = runs(&dir).pop().unwrap();
    let run = original.to_str().unwrap();

    // Bad input first, on the real recording.
    let (ok, text) = hitl(&["play", run, "--replace", "nosuch", "--dry-run"]);
    assert!(
        !ok && text.contains("no operator 'nosuch'") && text.contains("apriltag"),
        "{text}"
    );
    let lacking = write(
        &dir,
        "lacking.yaml",
        &format!(
            "name: lacking\noperators:\n  sim:\n    op: player\n    outputs: {{ image: Image, depth: Image }}\n    params: {{ recording: {run} }}\n"
        ),
    );
    let (ok, text) = hitl(&["check", lacking.to_str().unwrap()]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("output 'depth'")
            && text.contains("no /sim/depth")
            && text.contains("/sim/image (Image)"),
        "{text}"
    );
    let mistyped = write(
        &dir,
        "mistyped.yaml",
        &format!(
            "name: mistyped\noperators:\n  camera:\n    op: player\n    outputs: {{ image: Pose }}\n    params: {{ recording: {run}, from: sim }}\n"
        ),
    );
    let (ok, text) = hitl(&["check", mistyped.to_str().unwrap()]);
    assert!(
        !ok && text.contains("declared Pose, but the recording has /sim/image as Image"),
        "{text}"
    );

    // The replay: its own flow name, its own run directory beside the original.
    let port = free_port().to_string();
    let (ok, text) = hitl(&[
        "play",
        run,
        "--replace",
        "sim",
        "--replace",
        "expert",
        "--",
        "--timeout",
        "150",
        "--port",
        &port,
    ]);
    assert!(ok, "{text}");
    assert!(
        text.contains("replayed ") && text.contains("image "),
        "{text}"
    );
    let replay = runs(&dir).pop().unwrap();
    assert!(
        replay.to_string_lossy().ends_with("-replay-src-replay"),
        "{replay:?}"
    );
    // The hidden flow file is gone again.
    let left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");

    let output = Command::new(python())
        .arg(repo().join("tests/python/replay_check.py"))
        .arg(&original)
        .arg(&replay)
        .output()
        .unwrap();
    let text = output_text(&output);
    assert!(output.status.success(), "replay_check failed:\n{text}");
    eprintln!("{text}");
}

#[test]
fn an_empty_recording_directory_is_refused_naming_it() {
    let dir = temp_dir("replay-empty");
    let empty = dir.join("empty-run");
    std::fs::create_dir_all(&empty).unwrap();
    let flow = write(
        &dir,
        "flow.yaml",
        "name: empty\noperators:\n  sim:\n    op: player\n    outputs: { image: Image }\n    params: { recording: empty-run }\n",
    );
    let (ok, text) = hitl(&["check", flow.to_str().unwrap()]);
    assert!(!ok, "{text}");
    assert!(
        text.contains("empty-run") && text.contains("no manifest.json"),
        "{text}"
    );
    let (ok, text) = hitl(&["play", empty.to_str().unwrap(), "--replace", "sim"]);
    assert!(!ok && text.contains("no manifest.json"), "{text}");
}
