//! `hitl-flow param` against the embedded default while it flies: a live param of the scripted
//! pilot changed, read back, checked as the file's params are (a refused value keeps the old
//! one), and the next episodes' interventions follow it (counted in the recording's manifest).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{process::Command, time::Duration};

use hitl_flow_e2e::{
    events::{FlowEvent, UpEvents},
    *,
};

const WAIT: Duration = Duration::from_secs(60);

fn param(port: u16, args: &[&str]) -> (bool, String) {
    let output = Command::new(bin())
        .arg("param")
        .args(args)
        .args(["--port", &port.to_string()])
        .output()
        .unwrap();
    (output.status.success(), output_text(&output))
}

/// The id of the next episode to start, then waits for its end.
fn fly_one_episode(up: &mut UpEvents) -> u64 {
    let FlowEvent::EpisodeStarted { episode, .. } = up.wait_new("an episode start", WAIT, |e| {
        matches!(e, FlowEvent::EpisodeStarted { .. })
    }) else {
        unreachable!()
    };
    up.wait(
        "its end",
        WAIT * 2,
        |e| matches!(e, FlowEvent::EpisodeEnded { episode: n, .. } if *n == episode),
    );
    episode
}

#[test]
fn a_live_param_changes_in_flight_and_the_next_episodes_follow_it() {
    let dir = temp_dir("param");
    let runs = dir.join("runs");
    let port = free_port();
    let flow = repo().join("dataflows/sim-goto-tag.yaml");
    let mut up = UpEvents::start_on(
        port,
        &[
            "up",
            flow.to_str().unwrap(),
            "--set",
            &format!("recorder.dir={}", runs.display()),
        ],
    );
    // Every operator is running its loop once the first episode has started (the arbiter starts
    // one only with the pilot, the policy and the vehicle heard): each has declared what it
    // lets change by then.
    up.wait("the first episode", WAIT, |e| {
        matches!(e, FlowEvent::EpisodeStarted { .. })
    });
    let target = "sim-goto-tag/expert";

    let (ok, output) = param(port, &["list", "sim-goto-tag"]);
    assert!(ok, "{output}");
    assert!(output.contains("live (param set): gain,"), "{output}");
    assert!(
        output.contains("model = \"../policies/goto-tag.onnx\""),
        "{output}"
    );

    // A pilot that takes over at half a degree: every rollout gets an intervention.
    let (ok, output) = param(port, &["set", target, "handback_bearing_deg", "0.2"]);
    assert!(ok, "{output}");
    assert!(output.contains("(was the kind's default)"), "{output}");
    let (ok, output) = param(port, &["set", target, "takeover_bearing_deg", "0.5"]);
    assert!(ok, "{output}");
    let (ok, output) = param(port, &["get", target, "takeover_bearing_deg"]);
    assert!(ok && output.trim() == "0.5", "{output}");

    // The same rule as in the file: hand back below the takeover angle. Refused, and kept.
    let (ok, output) = param(port, &["set", target, "takeover_bearing_deg", "0.1"]);
    assert!(!ok, "{output}");
    assert!(
        output.contains("must be smaller than takeover_bearing_deg (0.1)"),
        "{output}"
    );
    assert!(output.contains("kept 0.5"), "{output}");
    let (_, output) = param(port, &["get", target, "takeover_bearing_deg"]);
    assert_eq!(output.trim(), "0.5");
    // Not every param is live.
    let (ok, output) = param(port, &["set", target, "seed", "3"]);
    assert!(
        !ok && output.contains("cannot change while the operator runs"),
        "{output}"
    );
    let (ok, output) = param(port, &["set", target, "gain", "lots"]);
    assert!(!ok && output.contains("gain"), "{output}");

    // An episode may already be under way: the first one to start after the change counts.
    let eager = fly_one_episode(&mut up);
    let (ok, output) = param(port, &["set", target, "supervise", "false"]);
    assert!(ok, "{output}");
    let hands_off = fly_one_episode(&mut up);

    let (ok, dumped) = param(port, &["dump", "sim-goto-tag"]);
    assert!(ok, "{dumped}");
    up.signal(libc::SIGINT);
    assert!(up.wait_exit(WAIT).success(), "{}", up.output());

    let run = std::fs::read_dir(&runs)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("manifest.json")).unwrap()).unwrap();
    let interventions = |id: u64| {
        manifest["episodes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == id)
            .unwrap_or_else(|| panic!("no episode {id}: {manifest:#}"))["interventions"]
            .as_u64()
            .unwrap()
    };
    assert!(interventions(eager) >= 1, "{manifest:#}");
    assert_eq!(interventions(hands_off), 0, "{manifest:#}");

    // The dump is a --params file that gives the flow the params it flew with.
    let file = write(&dir, "now.yaml", &dumped);
    let output = Command::new(bin())
        .args(["up", flow.to_str().unwrap(), "--print-env", "--params"])
        .arg(&file)
        .output()
        .unwrap();
    let text = output_text(&output);
    assert!(output.status.success(), "{text}");
    assert!(text.contains(r#""takeover_bearing_deg":0.5"#), "{text}");
    assert!(text.contains(r#""supervise":false"#), "{text}");
}
