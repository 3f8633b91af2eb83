#![allow(clippy::unwrap_used, clippy::expect_used, reason = "tests")]
//! `up --events json`: every event a tool waits on arrives, typed, on stdout — operators
//! started, ready, killed and restarted, episodes started and ended, the arbiter's e-stop, the
//! flow stopping and stopped — and stdout carries nothing else.

use std::{process::Command, time::Duration};

use hitl_flow_e2e::{
    bin,
    events::{FlowEvent, UpEvents},
    is_alive, repo, send_signal, temp_dir, write,
};

const WAIT: Duration = Duration::from_secs(30);

#[test]
fn operators_start_get_ready_exit_and_restart_then_the_flow_stops() {
    let dir = temp_dir("events-supervision");
    let flow = write(
        &dir,
        "flow.yaml",
        "name: events-supervision\n\
         operators:\n  \
           ticker:\n    op: ticker\n    params: { rate_hz: 50 }\n    \
             restart: { policy: on-failure, max_restarts: 3, backoff_ms: 50 }\n  \
           sink:\n    op: sink\n    inputs: { tick: ticker/tick }\n",
    );
    let mut up = UpEvents::start(&["up", &flow.to_string_lossy()]);
    let started = up.wait("flow_started", WAIT, |e| {
        matches!(e, FlowEvent::FlowStarted { .. })
    });
    let FlowEvent::FlowStarted {
        flow,
        mut operators,
    } = started
    else {
        unreachable!()
    };
    assert_eq!(flow, "events-supervision");
    operators.sort();
    assert_eq!(operators, ["sink", "ticker"]);

    let first = up.started("ticker", WAIT);
    up.started("sink", WAIT);
    up.ready("ticker", WAIT);
    up.ready("sink", WAIT);

    // A crash (SIGKILL) is a failure: exited with the signal, restarted under a new pid.
    send_signal(first, libc::SIGKILL);
    let exited = up.wait_new(
        "ticker's exit",
        WAIT,
        |e| matches!(e, FlowEvent::OperatorExited { operator, .. } if operator == "ticker"),
    );
    assert_eq!(
        exited,
        FlowEvent::OperatorExited {
            operator: "ticker".into(),
            code: None,
            signal: Some(libc::SIGKILL),
            restarting: true,
        }
    );
    let again = match up.wait_new(
        "ticker's restart",
        WAIT,
        |e| matches!(e, FlowEvent::OperatorStarted { operator, .. } if operator == "ticker"),
    ) {
        FlowEvent::OperatorStarted { pid, .. } => pid,
        _ => unreachable!(),
    };
    assert_ne!(again, first);
    assert!(is_alive(again));

    up.signal(libc::SIGINT);
    up.wait("flow_stopping", WAIT, |e| {
        matches!(e, FlowEvent::FlowStopping { .. })
    });
    let status = up.wait_exit(WAIT);
    assert!(status.success(), "up exited with {status}");
    assert_eq!(
        up.seen.last(),
        Some(&FlowEvent::FlowStopped {
            clean: true,
            reason: "interrupted".into()
        })
    );
    // Both stopped by the launcher: an exit each, none restarting.
    for operator in ["ticker", "sink"] {
        assert!(up.seen.iter().rev().any(|e| matches!(e,
            FlowEvent::OperatorExited { operator: o, restarting: false, .. } if o == operator)));
    }
}

#[test]
fn the_default_flow_reports_its_episodes_and_the_arbiters_estop() {
    let flow = repo().join("dataflows/sim-goto-tag.yaml");
    let mut up = UpEvents::start(&["up", &flow.to_string_lossy(), "--episodes", "1"]);
    let started = up.wait("an episode started", Duration::from_secs(120), |e| {
        matches!(e, FlowEvent::EpisodeStarted { .. })
    });
    let FlowEvent::EpisodeStarted { operator, kind, .. } = started else {
        unreachable!()
    };
    assert_eq!(operator, "arbiter");
    assert!(kind == "rollout" || kind == "demonstration", "{kind}");

    let estop = Command::new(bin())
        .args(["estop", "sim-goto-tag", "--port", &up.port.to_string()])
        .output()
        .unwrap();
    assert!(estop.status.success(), "{estop:?}");
    let entered = up.wait(
        "the arbiter's e-stop",
        WAIT,
        |e| matches!(e, FlowEvent::SafetyState { state, .. } if state == "e_stop"),
    );
    assert!(matches!(entered, FlowEvent::SafetyState { operator, .. } if operator == "arbiter"));

    // The e-stopped episode ends (the task calls it), which is the one `--episodes 1` waits for.
    let ended = up.wait("an episode's outcome", Duration::from_secs(120), |e| {
        matches!(e, FlowEvent::EpisodeEnded { .. })
    });
    assert!(matches!(ended, FlowEvent::EpisodeEnded { operator, .. } if operator == "task"));
    let status = up.wait_exit(WAIT);
    assert!(status.success(), "up exited with {status}");
    match up.seen.last() {
        Some(FlowEvent::FlowStopped {
            clean: true,
            reason,
        }) => {
            assert!(reason.starts_with("1 episodes:"), "{reason}")
        }
        other => panic!("last event {other:?}"),
    }
}
