//! A `run:` operator written in Python (eclipse-zenoh + cbor2, via python/hitl_flow) exchanging
//! typed messages with Rust operators: ticker (Rust) → doubler (Python) → sink (Rust).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use hitl_flow_e2e::*;

#[test]
fn python_operator_exchanges_typed_messages_with_rust_operators() {
    let dir = temp_dir("python");
    let file = write(&dir, "python.yaml", &python_doubler_flow("python"));
    let (status, output) = run_until(&file, "sink");
    assert!(output.contains(DOUBLED_ALL), "{output}");
    assert!(status.success(), "{status}\n{output}");
}

#[test]
fn rust_decodes_what_python_encodes_as_a_wrong_type_and_counts_it() {
    // A Python operator that sends something that is not a Tick: the Rust sink must count it as
    // undecodable rather than crash, and keep going.
    let dir = temp_dir("python-garbage");
    let python = python();
    let script = write(
        &dir,
        "garbage.py",
        "\
import time
from hitl_flow import Node
with Node.from_env() as node:
    out = node.output('tick')
    out.wait_for_subscribers(10.0)
    out.send({'not': 'a tick'})
    for count in range(5):
        out.send({'count': count, 'payload': b''})
    while node.running:  # stay until the flow stops (--until sink), as operators do
        time.sleep(0.01)
",
    );
    let file = write(
        &dir,
        "garbage.yaml",
        &format!(
            "\
name: garbage
operators:
  source:
    run: [{python}, {script}]
    outputs: {{ tick: Tick }}
  sink: {{ op: sink, inputs: {{ tick: source/tick }}, params: {{ expect: 5, fail_on_gap: false }} }}
",
            python = python.display(),
            script = script.display()
        ),
    );
    let (status, output) = run_until(&file, "sink");
    assert!(output.contains("dropped undecodable message"), "{output}");
    assert!(
        output.contains("done: received 5 ticks in order, 0 gaps, 1 undecodable"),
        "the wrong-typed message is counted, every tick arrives:\n{output}"
    );
    assert!(status.success(), "{status}\n{output}");
}
