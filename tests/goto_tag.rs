//! The embedded default flies: `up dataflows/sim-goto-tag.yaml --episodes N` over real Zenoh,
//! the real AprilTag detector and the real ONNX Runtime, from the evaluation start poses the
//! shipped policy never trained on.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::time::Duration;

use hitl_flow_e2e::{
    events::{FlowEvent, UpEvents},
    *,
};

/// Success rate floor on the evaluation set. Measured: see docs/benchmarks.md ("goto-tag").
const SUCCESS_FLOOR: f64 = 0.9;
const EPISODES: u64 = 10;
/// Episodes the arbiter's failsafe may abort on a loaded machine (below).
const MAX_ABORTED: u64 = 3;

#[test]
fn the_shipped_policy_reaches_the_tag_from_evaluation_starts() {
    let mut up = UpEvents::fly_the_default(EPISODES, 300);
    let status = up.wait_exit(Duration::from_secs(330));
    let output = up.output();
    assert!(status.success(), "{output}");
    let (summary, total, successes) = episode_summary(&output);
    assert_eq!(total, EPISODES, "{summary}");
    // The outcomes `--episodes` counted are the first EPISODES the task reported.
    let outcomes: Vec<&str> = up
        .seen
        .iter()
        .filter_map(|e| match e {
            FlowEvent::EpisodeEnded { outcome, .. } => Some(outcome.as_str()),
            _ => None,
        })
        .take(EPISODES as usize)
        .collect();
    assert_eq!(outcomes.len() as u64, EPISODES, "{:#?}", up.seen);
    let reported = outcomes.iter().filter(|o| **o == "success").count() as u64;
    assert_eq!(reported, successes, "{summary}: {outcomes:?}");
    // An episode the arbiter aborts was never judged: in this local flow that is its failsafe
    // on a stale policy or link, and what makes them stale here is a machine starved by the
    // tests beside this one (the policy acts on camera frames, and frames are skipped while
    // rendering is late; CI's rehearsals on 2 cores saw 2 of 10 aborted by `policy_stale`, one
    // 0.1 s into its episode). The rate on a quiet machine is the benchmark's
    // (docs/benchmarks.md, "goto-tag success rate"); here the policy's own rate over the
    // episodes it flew to a verdict, and most of them flown to one.
    let aborted = outcomes.iter().filter(|o| **o == "aborted").count() as u64;
    assert!(aborted <= MAX_ABORTED, "{aborted} aborted: {summary}");
    let judged = total - aborted;
    let rate = successes as f64 / judged as f64;
    eprintln!(
        "success rate {rate:.2} over {judged} judged episodes of the evaluation set ({summary})"
    );
    assert!(
        rate >= SUCCESS_FLOOR,
        "success rate {rate:.2} below {SUCCESS_FLOOR}: {summary}"
    );
    // Every episode's outcome was printed.
    let printed = output
        .lines()
        .filter(|l| l.contains(&format!("/{EPISODES}): ")))
        .count();
    assert_eq!(printed as u64, EPISODES, "{output}");
}

/// The run directory under `dir` (the one with a manifest).
fn run_dir(dir: &std::path::Path) -> std::path::PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("manifest.json").is_file())
        .unwrap_or_else(|| panic!("no run with a manifest under {}", dir.display()))
}

/// Without pixels: the same policy flies by the sim's camera model (`render: false`, the
/// policy and the task on `sim/features`); no image is drawn or recorded, and the policy
/// reaches the tag as it does through the detector.
#[test]
fn the_camera_model_flow_flies_the_same_policy_without_pixels() {
    const EPISODES: u64 = 5;
    let dir = temp_dir("features-flow");
    let flow = repo().join("dataflows/sim-goto-tag-features.yaml");
    let recordings = format!("recorder.dir={}", dir.display());
    let mut up = UpEvents::start(&[
        "up",
        &flow.to_string_lossy(),
        "--set",
        &recordings,
        "--episodes",
        &EPISODES.to_string(),
        "--timeout",
        "200",
    ]);
    let status = up.wait_exit(Duration::from_secs(230));
    let output = up.output();
    assert!(status.success(), "{output}");
    let (summary, total, successes) = episode_summary(&output);
    assert_eq!(total, EPISODES, "{summary}");
    let aborted = up
        .seen
        .iter()
        .filter(|e| matches!(e, FlowEvent::EpisodeEnded { outcome, .. } if outcome == "aborted"))
        .count() as u64;
    let judged = total.saturating_sub(aborted).max(1);
    assert!(aborted <= 1, "{aborted} aborted: {summary}");
    assert!(
        successes as f64 / judged as f64 >= SUCCESS_FLOOR,
        "{summary}"
    );
    let text = std::fs::read_to_string(run_dir(&dir).join("manifest.json")).unwrap();
    let manifest: serde_json::Value = serde_json::from_str(&text).unwrap();
    let inputs = &manifest["inputs"];
    let received = |input: &str| inputs[input]["received"].as_u64().unwrap_or(0);
    assert!(received("sim/features") > 0, "{inputs}");
    assert_eq!(received("sim/image"), 0, "no frame drawn: {inputs}");
    assert!(inputs.get("apriltag/features").is_none(), "{inputs}");
}
