//! The example flow over real Zenoh: every seq arrives in order at 1 kHz; Ctrl-C and --timeout
//! stop it in order; a SIGKILLed launcher leaves no operator behind.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::time::Duration;

use hitl_flow_e2e::{events::UpEvents, *};

const KHZ_FLOW: &str = "\
name: khz
operators:
  ticker: { op: ticker, params: { rate_hz: 1000, count: 10000 } }
  relay: { op: relay, inputs: { tick: ticker/tick } }
  sink: { op: sink, inputs: { tick: relay/tick }, params: { expect: 10000 } }
";

#[test]
fn every_tick_arrives_in_order_at_1khz_for_10s() {
    let dir = temp_dir("khz");
    let file = write(&dir, "khz.yaml", KHZ_FLOW);
    let (status, output) = run_until(&file, "sink");
    assert!(
        output.contains("done: received 10000 ticks in order, 0 gaps, 0 undecodable"),
        "{output}"
    );
    assert!(output.contains("sent 10000 ticks"), "{output}");
    assert!(status.success(), "{status}\n{output}");
}

fn example() -> String {
    repo().join("dataflows/example.yaml").display().to_string()
}

#[test]
fn ctrl_c_stops_producers_first_and_exits_zero() {
    let mut up = UpEvents::start(&["up", &example()]);
    let pids: Vec<u32> = ["sink", "relay", "ticker"]
        .iter()
        .map(|op| up.started(op, Duration::from_secs(10)))
        .collect();
    // The sink's own report: ticks flow end to end (no event says so).
    up.wait_line("sink | ", Duration::from_secs(15));
    up.wait_line("received", Duration::from_secs(15));
    up.signal(libc::SIGINT);
    let status = up.wait_exit(Duration::from_secs(30));
    let output = up.output();
    assert!(status.success(), "{status}\n{output}");
    let at = |needle: &str| {
        output
            .find(needle)
            .unwrap_or_else(|| panic!("{needle:?} missing:\n{output}"))
    };
    assert!(at("'ticker' stopped") < at("'relay' stopped"), "{output}");
    assert!(at("'relay' stopped") < at("'sink' stopped"), "{output}");
    assert!(output.contains("stopped cleanly (interrupted)"), "{output}");
    wait_all_gone(&pids, Duration::from_secs(5));
}

#[test]
fn timeout_stops_the_flow_cleanly() {
    let mut up = Running::start(&["up", &example(), "--timeout", "2"]);
    let status = up.wait_exit(Duration::from_secs(30));
    let output = up.output();
    assert!(status.success(), "{status}\n{output}");
    assert!(output.contains("stopped cleanly (timeout)"), "{output}");
    assert!(output.contains("in order, 0 gaps"), "{output}");
}

#[test]
fn sigkilled_launcher_leaves_no_operator_process() {
    let mut up = UpEvents::start(&["up", &example()]);
    let pids: Vec<u32> = ["sink", "relay", "ticker"]
        .iter()
        .map(|op| up.started(op, Duration::from_secs(10)))
        .collect();
    for op in ["sink", "relay", "ticker"] {
        up.ready(op, Duration::from_secs(15));
    }
    assert!(pids.iter().all(|p| is_alive(*p)));
    up.signal(libc::SIGKILL);
    up.wait_exit(Duration::from_secs(10));
    wait_all_gone(&pids, Duration::from_secs(10));
}

#[test]
fn megabyte_payloads_arrive_whole_and_in_order_through_a_relay() {
    // Large payloads take the zero-copy path (own segment, shared memory between local peers,
    // decoded in place); the sink checks every payload still starts with its tick's count.
    let dir = temp_dir("megabyte");
    let file = write(
        &dir,
        "megabyte.yaml",
        "\
name: megabyte
operators:
  ticker: { op: ticker, params: { rate_hz: 100, count: 300, payload_bytes: 1048576 } }
  relay: { op: relay, inputs: { tick: ticker/tick } }
  sink: { op: sink, inputs: { tick: relay/tick }, params: { expect: 300 } }
",
    );
    let (status, output) = run_until(&file, "sink");
    assert!(
        output.contains("done: received 300 ticks in order, 0 gaps, 0 undecodable, 0 corrupt, 314572800 payload bytes"),
        "{output}"
    );
    assert!(status.success(), "{status}\n{output}");
}
