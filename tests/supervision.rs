//! Restart policy and critical operators, with real processes.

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

#[test]
fn failing_operator_is_restarted_n_times_then_the_flow_fails() {
    let dir = temp_dir("restart");
    let file = write(
        &dir,
        "restart.yaml",
        "\
name: restart
operators:
  flaky:
    run: [sh, -c, 'echo attempt; exit 3']
    restart: { policy: on-failure, max_restarts: 2, backoff_ms: 50 }
  ticker: { op: ticker }
",
    );
    let mut up = Running::start(&["up", file.to_str().unwrap()]);
    let status = up.wait_exit(Duration::from_secs(30));
    let output = up.output();
    assert_eq!(status.code(), Some(3), "{output}");
    assert_eq!(
        output.matches("flaky | attempt").count(),
        3,
        "one start + 2 restarts:\n{output}"
    );
    assert!(
        output.contains("restarting in 50 ms (restart 1 of 2)"),
        "{output}"
    );
    assert!(
        output.contains("restarting in 100 ms (restart 2 of 2)"),
        "{output}"
    );
    assert!(output.contains("flow 'restart' failed: operator 'flaky' exited with code 3 after 2 restarts (max_restarts: 2)"), "{output}");
    assert!(
        output.contains("'ticker' stopped"),
        "the rest of the flow is stopped:\n{output}"
    );
}

/// Exit code 78 says a restart cannot mend the failure (a full disk): no restart, whatever the
/// policy, and the flow fails at once.
#[test]
fn an_operator_that_fails_for_good_is_never_restarted() {
    let dir = temp_dir("permanent");
    let file = write(
        &dir,
        "permanent.yaml",
        "\
name: permanent
operators:
  doomed:
    run: [sh, -c, 'echo attempt; exit 78']
    restart: { policy: always, max_restarts: 5, backoff_ms: 50 }
  ticker: { op: ticker }
",
    );
    let mut up = UpEvents::start(&["up", file.to_str().unwrap()]);
    let status = up.wait_exit(Duration::from_secs(30));
    assert_eq!(status.code(), Some(3), "{}", up.output());
    let starts = up
        .seen
        .iter()
        .filter(
            |e| matches!(e, FlowEvent::OperatorStarted { operator, .. } if operator == "doomed"),
        )
        .count();
    assert_eq!(starts, 1, "{:#?}", up.seen);
    assert!(
        up.seen.iter().any(|e| matches!(
            e,
            FlowEvent::OperatorExited { operator, code: Some(78), restarting: false, .. } if operator == "doomed"
        )),
        "{:#?}",
        up.seen
    );
}

#[test]
fn death_of_a_critical_operator_stops_the_flow_in_order() {
    let dir = temp_dir("critical");
    let file = write(
        &dir,
        "critical.yaml",
        "\
name: critical
operators:
  ticker: { op: ticker, params: { rate_hz: 50 } }
  relay: { op: relay, critical: true, inputs: { tick: ticker/tick } }
  sink: { op: sink, inputs: { tick: relay/tick } }
",
    );
    let mut up = UpEvents::start(&["up", file.to_str().unwrap()]);
    let relay = up.started("relay", Duration::from_secs(10));
    let others: Vec<u32> = ["sink", "ticker"]
        .iter()
        .map(|op| up.started(op, Duration::from_secs(10)))
        .collect();
    for op in ["sink", "relay", "ticker"] {
        up.ready(op, Duration::from_secs(15));
    }
    send_signal(relay, libc::SIGKILL);
    let status = up.wait_exit(Duration::from_secs(30));
    let output = up.output();
    assert_eq!(status.code(), Some(3), "{output}");
    assert!(
        output.contains("flow 'critical' failed: operator 'relay' killed by signal 9"),
        "{output}"
    );
    let at = |needle: &str| {
        output
            .find(needle)
            .unwrap_or_else(|| panic!("{needle:?} missing:\n{output}"))
    };
    assert!(at("'ticker' stopped") < at("'sink' stopped"), "{output}");
    wait_all_gone(&others, Duration::from_secs(5));
}

#[test]
fn critical_operator_that_exits_successfully_still_ends_the_flow() {
    let dir = temp_dir("critical-exit");
    let file = write(
        &dir,
        "critical.yaml",
        "\
name: critical-exit
operators:
  ticker: { op: ticker }
  guard: { run: [sh, -c, 'echo ready'], critical: true }
",
    );
    let mut up = Running::start(&["up", file.to_str().unwrap()]);
    let status = up.wait_exit(Duration::from_secs(30));
    let output = up.output();
    assert_eq!(status.code(), Some(3), "{output}");
    assert!(
        output.contains("critical operator 'guard' exited"),
        "{output}"
    );
}

#[test]
fn an_operator_failing_while_the_flow_stops_fails_the_flow() {
    // The sink expects more ticks than the ticker sends before --timeout: when stopped it exits
    // with an error, and a headless run must not report success.
    let dir = temp_dir("failed-stop");
    let file = write(
        &dir,
        "failed-stop.yaml",
        "\
name: failed-stop
operators:
  ticker: { op: ticker, params: { rate_hz: 20 } }
  sink: { op: sink, inputs: { tick: ticker/tick }, params: { expect: 100000 } }
",
    );
    let mut up = Running::start(&["up", file.to_str().unwrap(), "--timeout", "1"]);
    let status = up.wait_exit(Duration::from_secs(30));
    let output = up.output();
    assert_eq!(status.code(), Some(3), "{output}");
    assert!(
        output.contains("failed: operator 'sink' exited with code 1 while stopping"),
        "{output}"
    );
}
