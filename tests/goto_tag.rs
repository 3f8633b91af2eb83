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
    let rate = successes as f64 / total as f64;
    eprintln!("success rate {rate:.2} on the evaluation set ({summary})");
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
