//! Flow time (`clock: sim`, docs/flow-time.md) over real Zenoh and the real ONNX Runtime: the
//! features flow on the sim's clock gives the same episodes twice, and an operator whose loop
//! stalls for two seconds of wall time trips no failsafe there — while the same stall on the
//! wall clock does, so the test can fail.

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

const EPISODES: u64 = 3;

/// `up` of the features flow on `clock`, recording into a temporary directory.
fn fly_features(clock: &str, episodes: u64, tag: &str) -> UpEvents {
    let dir = temp_dir(tag);
    let flow = repo().join("dataflows/sim-goto-tag-features.yaml");
    let recordings = format!("recorder.dir={}", dir.display());
    let clock = format!("clock={clock}");
    UpEvents::start(&[
        "up",
        &flow.to_string_lossy(),
        "--var",
        &clock,
        "--set",
        &recordings,
        "--episodes",
        &episodes.to_string(),
        "--timeout",
        "200",
    ])
}

/// Every episode's end as the task judged it: number, outcome, flow time taken, detail.
fn episodes(up: &UpEvents) -> Vec<(u64, String, String, String)> {
    up.seen
        .iter()
        .filter_map(|e| match e {
            FlowEvent::EpisodeEnded {
                episode,
                outcome,
                elapsed_s,
                detail,
                ..
            } => Some((
                *episode,
                outcome.clone(),
                format!("{elapsed_s:.3}"),
                detail.clone(),
            )),
            _ => None,
        })
        .collect()
}

/// Safety states the arbiter entered while the flow flew: once `up` stops it, the vehicle goes
/// first and the arbiter's failsafe on its loss is what it must do.
fn failsafes(up: &UpEvents) -> Vec<FlowEvent> {
    up.seen
        .iter()
        .take_while(|e| !matches!(e, FlowEvent::FlowStopping { .. }))
        .filter(|e| matches!(e, FlowEvent::SafetyState { .. }))
        .cloned()
        .collect()
}

#[test]
fn the_same_flow_and_seeds_give_the_same_episodes_twice_in_flow_time() {
    let mut runs = Vec::new();
    for run in 0..2 {
        let mut up = fly_features("sim", EPISODES, &format!("flow-time-twice-{run}"));
        let status = up.wait_exit(Duration::from_secs(230));
        let output = up.output();
        assert!(status.success(), "{output}");
        assert!(failsafes(&up).is_empty(), "{:#?}", up.seen);
        // `--episodes` stops the flow once it has counted them; in flow time the next episode
        // may have begun by then (the stop aborts it): the first EPISODES are compared.
        let ended: Vec<_> = episodes(&up).into_iter().take(EPISODES as usize).collect();
        assert_eq!(ended.len() as u64, EPISODES, "{:#?}", up.seen);
        runs.push(ended);
    }
    // To the millisecond of flow time: the same steps, the same commands, the same outcomes.
    assert_eq!(runs[0], runs[1]);
}

/// Stalls the policy's loop for two seconds of wall time once an episode flies — its main
/// thread stopped as a debugger's breakpoint stops it, its Zenoh session alive — then lets it go
/// on. Returns the flow's events.
fn freeze_the_policy_mid_episode(clock: &str) -> UpEvents {
    let mut up = fly_features(clock, 2, &format!("flow-time-freeze-{clock}"));
    let policy = up.started("policy", Duration::from_secs(60));
    up.wait("an episode flying", Duration::from_secs(120), |e| {
        matches!(e, FlowEvent::EpisodeStarted { episode: 1, .. })
    });
    // The stall itself is the stimulus: two seconds of the machine's time.
    freeze_thread(policy, Duration::from_secs(2));
    let status = up.wait_exit(Duration::from_secs(230));
    let output = up.output();
    assert!(status.success(), "{output}");
    up
}

#[test]
fn a_policy_stalled_for_two_seconds_trips_no_failsafe_in_flow_time() {
    let up = freeze_the_policy_mid_episode("sim");
    assert!(failsafes(&up).is_empty(), "{:#?}", up.seen);
    let ended: Vec<_> = episodes(&up).into_iter().take(2).collect();
    assert_eq!(ended.len(), 2, "{:#?}", up.seen);
    assert!(ended.iter().all(|e| e.1 != "aborted"), "{ended:?}");
}

#[test]
fn the_same_stall_on_the_wall_clock_trips_the_failsafe() {
    let up = freeze_the_policy_mid_episode("wall");
    let failsafe = failsafes(&up);
    assert!(
        failsafe
            .iter()
            .any(|e| matches!(e, FlowEvent::SafetyState { state, .. } if state == "failsafe")),
        "{:#?}",
        up.seen
    );
}
