//! The Python SDK's event loop (`node.events()`, python/hitl_flow): an operator waiting on an
//! input, a timer and control requests at once, in real flows over real Zenoh.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{process::Command, sync::mpsc, time::Duration};

use hitl_flow_e2e::{events::UpEvents, *};
use zenoh::Wait;

#[test]
fn events_example_relays_every_tick_reports_on_its_timer_and_ends_at_shutdown() {
    let dir = temp_dir("python-events");
    let python = python();
    let script = repo().join("examples/python/events.py");
    let file = write(
        &dir,
        "events.yaml",
        &format!(
            "\
name: python-events
operators:
  ticker: {{ op: ticker, params: {{ rate_hz: 200, count: 400 }} }}
  relay:
    run: [{python}, {script}]
    inputs: {{ tick: ticker/tick }}
    outputs: {{ tick: Tick }}
    params: {{ report_every_s: 0.2 }}
  sink: {{ op: sink, inputs: {{ tick: relay/tick }}, params: {{ expect: 400 }} }}
",
            python = python.display(),
            script = script.display()
        ),
    );
    let (status, output) = run_until(&file, "sink");
    assert!(
        output.contains("done: received 400 ticks in order, 0 gaps, 0 undecodable"),
        "{output}"
    );
    assert!(status.success(), "{status}\n{output}");
    // 400 ticks at 200 Hz take 2 s: the 0.2 s timer fired in between, and the last line is
    // written after SIGTERM ended the loop (an operator stuck in its wait would be killed
    // without it).
    assert!(
        output.contains("ticks relayed, worst delay"),
        "no timer report:\n{output}"
    );
    let done = output
        .lines()
        .find(|l| l.contains("done: relayed 400 ticks, "))
        .unwrap_or_else(|| panic!("no final line from the Python operator:\n{output}"));
    let reports: u32 = done
        .rsplit(", ")
        .next()
        .unwrap()
        .trim_end_matches(" reports")
        .parse()
        .unwrap();
    assert!(reports >= 1, "{done}");
}

#[test]
fn a_python_operator_answers_hitl_flow_estop() {
    let dir = temp_dir("python-estop");
    let python = python();
    let script = write(
        &dir,
        "vehicle.py",
        "\
from hitl_flow import Node, log

with Node.from_env() as node:
    node.control('estop')
    node.control('estop/reset')
    beat = node.output('beat')  # declared after the control: a beat seen means it is declared
    state = 'Manual'
    for event in node.events(timers={'beat': 0.05}):
        if event.kind == 'timer':
            beat.send({'count': beat.next_seq, 'payload': b''})
        elif event.kind == 'control':
            reset = event.name == 'estop/reset'
            state = 'Landed' if reset else 'EStop'
            log(node.name, f'estop request, reset={reset}')
            event.reply({'ok': True, 'operator': node.name, 'state': state, 'message': 'landing in place'})
    log(node.name, f'stopped in {state}')
",
    );
    let file = write(
        &dir,
        "estop.yaml",
        &format!(
            "\
name: pyestop
operators:
  vehicle:
    run: [{python}, {script}]
    outputs: {{ beat: Tick }}
",
            python = python.display(),
            script = script.display()
        ),
    );
    let mut up = UpEvents::start(&["up", file.to_str().unwrap()]);
    up.ready("vehicle", Duration::from_secs(30));
    let watcher = client(up.port);
    let (tx, beats) = mpsc::sync_channel(1);
    let _subscriber = watcher
        .declare_subscriber("hitl/pyestop/vehicle/beat")
        .callback(move |_| {
            let _ = tx.try_send(()); // one beat is all the test waits for
        })
        .wait()
        .unwrap();
    beats
        .recv_timeout(Duration::from_secs(30))
        .unwrap_or_else(|_| panic!("no beat from the Python operator:\n{}", up.output()));

    let port = up.port.to_string();
    let estop = |args: &[&str]| {
        let output = Command::new(bin())
            .arg("estop")
            .args(args)
            .args(["--port", &port])
            .output()
            .unwrap();
        (output.status.success(), output_text(&output))
    };
    let (ok, text) = estop(&["pyestop"]);
    assert!(ok, "{text}");
    assert!(
        text.contains("pyestop/vehicle: ok, state EStop: landing in place"),
        "{text}"
    );
    // The operator's own lines: it took each request (no event says so).
    up.wait_line("estop request, reset=False", Duration::from_secs(10));
    let (ok, text) = estop(&["pyestop", "--reset"]);
    assert!(ok, "{text}");
    assert!(text.contains("pyestop/vehicle: ok, state Landed"), "{text}");
    up.wait_line("estop request, reset=True", Duration::from_secs(10));

    up.signal(libc::SIGINT);
    assert!(
        up.wait_exit(Duration::from_secs(30)).success(),
        "{}",
        up.output()
    );
    assert!(up.output().contains("stopped in Landed"), "{}", up.output());
}

#[test]
fn events_serve_sources_in_priority_and_end_at_once_at_shutdown() {
    // Priority, latest/every inputs, drift-free timers, control replies, stop() and SIGTERM,
    // checked inside one Python process over a local Zenoh session.
    let output = Command::new(python())
        .arg(repo().join("tests/python/events_check.py"))
        .output()
        .unwrap();
    let text = output_text(&output);
    assert!(output.status.success(), "{text}");
    assert!(text.contains("events_check: ok"), "{text}");
}
