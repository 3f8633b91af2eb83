//! One flow, one owner: a second `hitl-flow up` of a flow that is already running refuses to
//! start and says where the first runs, instead of joining it and mixing the two flows'
//! messages; a flow of another name runs beside it, and once the owner stops the name is free.
//!
//! A secured agent (mutual TLS on loopback) knows who asks it to start a flow from the request
//! itself — its sender's certificate and signature — and whether that sender holds the flow's
//! owner token from the tokens it follows, so it answers at once: a lab certificate that is not
//! one of its ground stations, a request with no proof, and a ground station's request for a
//! flow it holds no token of are each refused with one line; the owner's `up` is obeyed. The
//! same across two network namespaces, the agent on the drone's side of the link.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    path::{Path, PathBuf},
    process::Command,
    time::{Duration, Instant},
};

use hitl_flow_e2e::{events::UpEvents, netns::Net, *};
use hitl_launch::{
    remote::protocol::{Answer, StartRequest, PROTOCOL, VERSION},
    security::{self, proof, Identity},
};
use zenoh::Wait;

const WAIT: Duration = Duration::from_secs(30);

fn flow(dir: &std::path::Path, name: &str) -> std::path::PathBuf {
    write(
        dir,
        &format!("{name}.yaml"),
        &format!(
            "\
name: {name}
operators:
  ticker: {{ op: ticker, params: {{ rate_hz: 20 }} }}
  sink: {{ op: sink, inputs: {{ tick: ticker/tick }} }}
"
        ),
    )
}

#[test]
fn a_second_up_of_a_running_flow_is_refused_naming_the_first() {
    let dir = temp_dir("owner");
    let port = free_port();
    let owned = flow(&dir, "owned");
    let mut first = UpEvents::start_on(port, &["up", owned.to_str().unwrap()]);
    first.started("sink", WAIT);

    let second = Command::new(bin())
        .args(["up", owned.to_str().unwrap()])
        .env("HITL_ROUTER_PORT", port.to_string())
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    let text = output_text(&second);
    assert!(!second.status.success(), "the second up ran:\n{text}");
    assert!(
        text.contains("flow 'owned' is already running: `hitl-flow up` on host")
            && text.contains(&format!("pid {}", first.child.id())),
        "{text}"
    );
    assert!(!text.contains("started '"), "it started something:\n{text}");

    // Another name on the same network is another flow: it runs.
    let other = flow(&dir, "other");
    let mut beside = UpEvents::start_on(port, &["up", other.to_str().unwrap()]);
    beside.started("sink", WAIT);
    beside.signal(libc::SIGINT);
    assert!(beside.wait_exit(WAIT).success(), "{}", beside.output());

    // Once the owner has stopped, the name is free again.
    first.signal(libc::SIGINT);
    assert!(first.wait_exit(WAIT).success(), "{}", first.output());
    let mut again = UpEvents::start_on(port, &["up", owned.to_str().unwrap()]);
    again.started("sink", WAIT);
    again.signal(libc::SIGINT);
    assert!(again.wait_exit(WAIT).success(), "{}", again.output());
}

/// A lab CA and certificates for `gcs` (the agent's ground station), `drone3` (the agent) and
/// `other` (a lab member the agent does not serve), and a secured agent `drone3` on loopback.
struct SecuredLab {
    dir: PathBuf,
    listen: String,
    agent: Collected,
}

/// A lab CA in `dir/lab` and certificates for gcs, drone3 and other.
fn issue_certs(dir: &Path) {
    for args in [
        &["init", "--dir", "lab"][..],
        &["issue", "gcs", "drone3", "other", "--dir", "lab"],
    ] {
        let out = Command::new(bin())
            .arg("certs")
            .args(args)
            .current_dir(dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", output_text(&out));
    }
}

impl SecuredLab {
    fn new(test: &str) -> SecuredLab {
        let dir = temp_dir(test);
        issue_certs(&dir);
        let listen = format!("tcp/127.0.0.1:{}", free_port());
        let cert = dir.join("lab/drone3");
        let agent = start_agent(
            "drone3",
            &[
                "--tls",
                cert.to_str().unwrap(),
                "--allow-gcs",
                "gcs",
                "--listen",
                &listen,
                "--root",
                dir.to_str().unwrap(),
            ],
            &dir.join("edge-logs"),
        );
        SecuredLab { dir, listen, agent }
    }

    fn cert(&self, name: &str) -> PathBuf {
        self.dir.join("lab").join(name)
    }

    fn flow(&self, name: &str) -> PathBuf {
        placed_flow(&self.dir, name)
    }

    /// `up FLOW --tls lab/CERT --connect AGENT`.
    fn up(&self, flow: &Path, cert: &str) -> UpEvents {
        let logs = self.dir.join(format!("{cert}-logs"));
        UpEvents::start(&[
            "up",
            flow.to_str().unwrap(),
            "--tls",
            self.cert(cert).to_str().unwrap(),
            "--connect",
            &self.listen,
            "--timeout",
            "60",
            "--log-dir",
            logs.to_str().unwrap(),
        ])
    }

    /// The agent's answer to a start request sent by hand from a session holding `cert`'s
    /// certificate: signed by it when `signed`.
    fn ask_start(&self, cert: &str, request: &StartRequest, signed: bool) -> Answer {
        let identity = Identity::load(&self.cert(cert)).unwrap();
        let mut config = serde_json::json!({
            "mode": "client",
            "connect": { "endpoints": [&self.listen] },
            "scouting": { "multicast": { "enabled": false } },
        });
        security::secure(&mut config, &identity).unwrap();
        let session = zenoh::open(zenoh::Config::from_json5(&config.to_string()).unwrap())
            .wait()
            .unwrap();
        let payload = serde_json::to_vec(request).unwrap();
        let mut get = session
            .get("hitl/@agent/drone3/start")
            .payload(payload.clone())
            .timeout(WAIT);
        if signed {
            let proof = proof::sign(&identity, "start", "drone3", &payload).unwrap();
            get = get.attachment(serde_json::to_vec(&proof).unwrap());
        }
        let replies = get.wait().unwrap();
        let reply = replies.recv().expect("the agent did not answer");
        let answer: Answer =
            serde_json::from_slice(&reply.result().unwrap().payload().to_bytes()).unwrap();
        session.close().wait().unwrap();
        answer
    }
}

/// A flow whose ticker runs on agent drone3 and whose sink stays on the ground station.
fn placed_flow(dir: &Path, name: &str) -> PathBuf {
    write(
        dir,
        &format!("{name}.yaml"),
        &format!(
            "name: {name}\nmachines: {{ edge: {{ agent: drone3 }} }}\noperators:\n  \
             ticker: {{ op: ticker, machine: edge, params: {{ rate_hz: 20 }} }}\n  \
             sink: {{ op: sink, inputs: {{ tick: ticker/tick }} }}\n"
        ),
    )
}

/// A start request for `flow` in the name of `owner`, starting nothing.
fn start_request(flow: &str, owner: &str) -> StartRequest {
    StartRequest {
        protocol: PROTOCOL,
        version: VERSION.into(),
        flow: flow.into(),
        owner: owner.into(),
        nonce: proof::nonce(),
        grace_ms: 1000,
        operators: Vec::new(),
    }
}

#[test]
fn a_secured_agent_refuses_an_up_that_does_not_own_the_flow() {
    let mut lab = SecuredLab::new("owner-secured-refused");
    let flow = lab.flow("not-yours");

    // A lab certificate that is not one of the agent's ground stations: `up` fails, saying so.
    let asked = Instant::now();
    let mut up = lab.up(&flow, "other");
    let status = up.wait_exit(WAIT);
    let output = up.output();
    eprintln!("the refused up ran {:?} in all", asked.elapsed());
    assert!(!status.success(), "{status}\n{output}");
    let refusal = "agent 'drone3' refuses to start flow 'not-yours': it comes from 'other', \
                   which is not a ground station of this agent (--allow-gcs gcs)";
    assert!(output.contains(refusal), "{output}");
    lab.agent
        .wait_for(&format!("refused a start: {refusal}"), WAIT);
    assert!(
        children_of(lab.agent.pid()).is_empty(),
        "the agent runs something"
    );

    // The ground station's own certificate, but no proof: refused.
    let unsigned = lab.ask_start("gcs", &start_request("not-yours", "gcs-1"), false);
    assert!(!unsigned.ok, "{unsigned:?}");
    assert!(
        unsigned.message.contains("carries no proof of who sent it"),
        "{unsigned:?}"
    );
    // Signed by the ground station, for a flow whose owner token it does not hold: refused.
    let tokenless = lab.ask_start("gcs", &start_request("not-yours", "gcs-1"), true);
    assert!(!tokenless.ok, "{tokenless:?}");
    assert!(
        tokenless.message.contains(
            "`up` gcs-1 of ground station 'gcs' does not own it (nobody holds its owner token)"
        ),
        "{tokenless:?}"
    );
    // Signed by a lab member the agent does not serve: refused, naming it.
    let stranger = lab.ask_start("other", &start_request("not-yours", "other-1"), true);
    assert!(
        !stranger.ok && stranger.message.contains("it comes from 'other'"),
        "{stranger:?}"
    );
    assert!(
        children_of(lab.agent.pid()).is_empty(),
        "the agent runs something"
    );
}

#[test]
fn a_secured_agent_accepts_the_owners_up_at_once() {
    let mut lab = SecuredLab::new("owner-secured-accepted");
    let flow = lab.flow("yours");
    let asked = Instant::now();
    let mut up = lab.up(&flow, "gcs");
    let accepted = up.wait_line("agent 'drone3': starting ticker for `up` ", WAIT);
    eprintln!(
        "accepted {:?} after up started: {accepted}",
        asked.elapsed()
    );
    assert!(accepted.contains("of ground station 'gcs'"), "{accepted}");
    up.started("sink", WAIT);
    lab.agent.wait_for("started 'ticker'", WAIT);
    up.signal(libc::SIGINT);
    let status = up.wait_exit(WAIT);
    assert!(status.success(), "{status}\n{}", up.output());
}

#[test]
fn across_two_namespaces_a_secured_agent_refuses_a_stranger_at_once_and_obeys_the_owner() {
    let Some(net) = Net::for_test("owner::across_two_namespaces") else {
        return;
    };
    let dir = temp_dir("owner-netns");
    issue_certs(&dir);
    let cert = |name: &str| dir.join("lab").join(name).display().to_string();
    let agent_at = format!("tcp/{}:7451", net.edge.addr);
    let edge_logs = dir.join("edge-logs");
    let mut agent = net.edge.start(
        &bin(),
        &[
            "agent",
            "--name",
            "drone3",
            "--tls",
            &cert("drone3"),
            "--allow-gcs",
            "gcs",
            "--listen",
            &agent_at,
            "--root",
            dir.to_str().unwrap(),
        ],
        &[("HITL_LOG_DIR", edge_logs.to_str().unwrap())],
    );
    agent.wait_for("agent 'drone3' (protocol", WAIT);
    let flow = placed_flow(&dir, "across");
    let up = |name: &str| {
        let logs = dir.join(format!("{name}-logs"));
        net.gcs.start(
            &bin(),
            &[
                "up",
                flow.to_str().unwrap(),
                "--tls",
                &cert(name),
                "--connect",
                &agent_at,
                "--timeout",
                "60",
            ],
            &[("HITL_LOG_DIR", logs.to_str().unwrap())],
        )
    };

    let asked = Instant::now();
    let mut stranger = up("other");
    stranger.wait_for("refuses to start flow 'across'", WAIT);
    eprintln!(
        "the stranger's up refused {:?} after it started",
        asked.elapsed()
    );
    let status = stranger.wait_exit(WAIT);
    eprintln!("the stranger's up ran {:?} in all", asked.elapsed());
    let output = stranger.output();
    assert!(!status.success(), "{status}\n{output}");
    let refusal = "agent 'drone3' refuses to start flow 'across': it comes from 'other', which \
                   is not a ground station of this agent (--allow-gcs gcs)";
    assert!(output.contains(refusal), "{output}");
    agent.wait_for(&format!("refused a start: {refusal}"), WAIT);
    assert!(
        children_of(agent.pid()).is_empty(),
        "the agent runs something"
    );

    let asked = Instant::now();
    let mut owner = up("gcs");
    let accepted = owner.wait_for("agent 'drone3': starting ticker for `up` ", WAIT);
    eprintln!(
        "the owner's up accepted {:?} after it started: {accepted}",
        asked.elapsed()
    );
    assert!(accepted.contains("of ground station 'gcs'"), "{accepted}");
    owner.wait_for("drone3 | started 'ticker'", WAIT);
    owner.wait_for("started 'sink'", WAIT);
    owner.signal(libc::SIGINT);
    let status = owner.wait_exit(WAIT);
    assert!(status.success(), "{status}\n{}", owner.output());
}
