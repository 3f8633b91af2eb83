//! Zenoh's transport limits (docs/security.md, "Transport limits"), across two network
//! namespaces: a peer on the drone's link that opens hundreds of TCP connections to the agent's
//! port and never says a word on them — each holds a place in the agent's accept queue until
//! its handshake times out, and is opened again as soon as it is closed — does not keep the
//! ground station out: its `up` reaches the agent and starts the flow there.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::time::{Duration, Instant};

use hitl_flow_e2e::{netns::Net, *};

const WAIT: Duration = Duration::from_secs(60);
/// Silent connections held open: three times Zenoh's default `accept_pending` (100), which
/// would keep every new session out.
const HELD: usize = 300;

/// Opens `argv[3]` TCP connections to `argv[1]:argv[2]` and keeps that many open, sending
/// nothing: any the far end closes is opened again at once. Says `holding N` once all are open.
const HOLD: &str = r#"
import select, socket, sys
host, port, count = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
def connect():
    return socket.create_connection((host, port), timeout=5)
held = [connect() for _ in range(count)]
print(f"holding {len(held)}", flush=True)
while True:
    closed, _, _ = select.select(held, [], [], 1.0)
    for s in closed:
        if not s.recv(1):
            held.remove(s)
            s.close()
            held.append(connect())
"#;

#[test]
fn hundreds_of_silent_connections_to_an_agent_do_not_keep_a_new_session_out() {
    let Some(net) = Net::for_test("accept_limits") else {
        return;
    };
    let dir = temp_dir("accept-limits");
    let agent_at = format!("tcp/{}:7451", net.edge.addr);
    let edge_logs = dir.join("edge-logs");
    let mut agent = net.edge.start(
        &bin(),
        &[
            "agent",
            "--name",
            "drone4",
            "--insecure",
            "--listen",
            &agent_at,
            "--root",
            dir.to_str().unwrap(),
        ],
        &[("HITL_LOG_DIR", edge_logs.to_str().unwrap())],
    );
    agent.wait_for("agent 'drone4' (protocol", WAIT);

    let mut holder = net.gcs.start(
        &python(),
        &["-c", HOLD, net.edge.addr, "7451", &HELD.to_string()],
        &[],
    );
    holder.wait_for(&format!("holding {HELD}"), WAIT);

    let flow = write(
        &dir,
        "flow.yaml",
        "name: crowded\nmachines: { edge: { agent: drone4 } }\noperators:\n  \
         ticker: { op: ticker, machine: edge, params: { rate_hz: 20 } }\n  \
         sink: { op: sink, inputs: { tick: ticker/tick } }\n",
    );
    let gcs_logs = dir.join("gcs-logs");
    let asked = Instant::now();
    let mut up = net.gcs.start(
        &bin(),
        &[
            "up",
            flow.to_str().unwrap(),
            "--connect",
            &agent_at,
            "--timeout",
            "60",
        ],
        &[("HITL_LOG_DIR", gcs_logs.to_str().unwrap())],
    );
    up.wait_for("drone4 | started 'ticker'", WAIT);
    up.wait_for("started 'sink'", WAIT);
    eprintln!(
        "with {HELD} silent connections held, the flow started on the agent {:?} after `up`",
        asked.elapsed()
    );
    // The crowd was there all along.
    assert!(is_alive(holder.pid()), "{}", holder.output());
    up.signal(libc::SIGINT);
    let status = up.wait_exit(WAIT);
    assert!(status.success(), "{status}\n{}", up.output());
    holder.signal(libc::SIGKILL);
}
