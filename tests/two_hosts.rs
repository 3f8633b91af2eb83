//! One flow, two machines: two network namespaces joined by a veth pair (tests/support/netns.rs)
//! stand for the ground station ("gcs", 10.77.0.1) and the drone's companion computer ("edge",
//! 10.77.0.2). The agent runs on the edge, `up` on the GCS, and the sim goto-tag flow flies
//! across them with the sim, the AprilTag detector and the policy on the edge. The agent's root
//! holds only the world's files: the policy's model travels from the GCS with the start request.
//!
//! - It flies; a second `up` of the running flow from the edge is refused naming the first; the
//!   agent refuses a start from a non-owner, from another protocol and of a kind it lacks;
//!   killing the agent with SIGKILL leaves no operator process of the edge behind; a silent cut
//!   of the link makes the edge's sim hover within 0.5 s and land after its hold, on its own.
//! - A loud cut: the GCS's `up` and its operators killed mid-flight (the edge's connections are
//!   closed, not silent): the same failsafe, and the agent stops the edge's operators after
//!   its hold, none left behind.
//! - Where the kernel has netem: the flow still flies over 50 ms ± 20 ms delay and 5 % loss
//!   each way; where it has not, the test says so and what it skipped.
//! - Secured (`--tls` on both sides): the flow flies over mutual TLS; another lab certificate
//!   on the drone's side of the link sees the flow but its e-stop reaches nothing; the ground
//!   station's own e-stop stops both sides.
//!
//! Needs root (`ip netns`); without it each test says why and passes without running, unless
//! `HITL_REQUIRE_NETNS=1` (as in CI, `.ci/run`) makes that a failure.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    os::unix::process::ExitStatusExt,
    path::{Path, PathBuf},
    time::{Duration, Instant, SystemTime},
};

use hitl_flow_e2e::{
    logfile::wait_in_file,
    netns::{Net, Netem},
    *,
};
use hitl_launch::remote::protocol::PROTOCOL;

/// The port the agent listens on, on the edge's end of the link.
const AGENT_PORT: u16 = 7451;
const WAIT: Duration = Duration::from_secs(60);
/// The operators the flow places on the edge, and those that stay on the GCS.
const EDGE_OPERATORS: [&str; 3] = ["sim", "apriltag", "policy"];
const GCS_OPERATORS: [&str; 3] = ["expert", "task", "arbiter"];
/// The sim's `land_timeout_s` in [`flow`], and the agent's hold after its owner is gone: that
/// plus 5 s for the landing (docs/machines.md).
const LAND_AFTER: Duration = Duration::from_secs(2);
const AGENT_HOLD: Duration = Duration::from_secs(7);

/// One test's two hosts, its flow file and each host's log directory.
struct TwoHosts {
    net: Net,
    /// Where the GCS reaches the agent.
    agent_at: String,
    file: String,
    /// The agent's --root: the world's files only. The policy's model is not there: it travels
    /// from the GCS with the start request.
    edge_root: PathBuf,
    edge_logs: PathBuf,
    gcs_logs: PathBuf,
}

impl TwoHosts {
    /// `None`, saying why, where namespaces cannot be made here.
    fn new(test: &str) -> Option<TwoHosts> {
        let dir = temp_dir(test);
        let net = match Net::new() {
            Ok(net) => net,
            // CI sets it: there a missing namespace is a broken machine, and a skip would pass
            // every two-hosts test without running one.
            Err(reason) if std::env::var_os("HITL_REQUIRE_NETNS").is_some_and(|v| v == "1") => {
                panic!(
                    "two_hosts::{test}: network namespaces are not available here ({reason}), \
                     and HITL_REQUIRE_NETNS=1 requires them; run as root with iproute2"
                )
            }
            Err(reason) => {
                eprintln!(
                    "SKIPPED two_hosts::{test}: network namespaces are not available here \
                     ({reason}); run as root with iproute2 (HITL_REQUIRE_NETNS=1 makes this a \
                     failure)"
                );
                return None;
            }
        };
        let edge_root = dir.join("edge-root");
        std::fs::create_dir_all(&edge_root).unwrap();
        if !edge_root.join("configs").exists() {
            std::os::unix::fs::symlink(repo().join("configs"), edge_root.join("configs")).unwrap();
        }
        Some(TwoHosts {
            agent_at: format!("tcp/{}:{AGENT_PORT}", net.edge.addr),
            edge_root,
            net,
            file: flow(&dir).to_str().unwrap().to_owned(),
            edge_logs: dir.join("edge-logs"),
            gcs_logs: dir.join("gcs-logs"),
        })
    }

    /// `hitl-flow agent --name drone1 --insecure` on the edge, serving from its own root, once
    /// it is up: the namespaces' link is the isolated network an open agent needs.
    fn agent(&self) -> Collected {
        self.agent_with(&["--insecure"])
    }

    /// [`Self::agent`] with more arguments (`--tls`).
    fn agent_with(&self, more: &[&str]) -> Collected {
        let root = &self.edge_root;
        let mut args = vec![
            "agent",
            "--name",
            "drone1",
            "--root",
            root.to_str().unwrap(),
            "--listen",
            &self.agent_at,
        ];
        args.extend_from_slice(more);
        let mut agent = self.net.edge.start(
            &bin(),
            &args,
            &[("HITL_LOG_DIR", self.edge_logs.to_str().unwrap())],
        );
        agent.wait_for(&format!("agent 'drone1' (protocol {PROTOCOL}"), WAIT);
        agent
    }

    /// `hitl-flow up FLOW --connect AGENT ARGS` on the GCS.
    fn up(&self, args: &[&str]) -> Collected {
        let mut all = vec!["up", &self.file, "--connect", &self.agent_at];
        all.extend_from_slice(args);
        self.net.gcs.start(
            &bin(),
            &all,
            &[("HITL_LOG_DIR", self.gcs_logs.to_str().unwrap())],
        )
    }

    /// A log file of the edge's latest run of the flow (`sim.log`, the agent's `hitl-flow.log`).
    fn edge_log(&self, name: &str) -> PathBuf {
        self.edge_logs.join("two-hosts/latest").join(name)
    }
}

/// The goto-tag rollout flow with the camera, detector, policy and vehicle on the edge; the
/// scripted human, the task and the arbiter on the GCS. Relative paths: on the edge they
/// resolve under the agent's --root, on the GCS (where `check` runs) beside the flow file.
fn flow(dir: &Path) -> PathBuf {
    for name in ["configs", "policies"] {
        let link = dir.join(name);
        if !link.exists() {
            std::os::unix::fs::symlink(repo().join(name), link).unwrap();
        }
    }
    write(
        dir,
        "two-hosts.yaml",
        r#"
name: two-hosts
machines:
  gcs: {}
  edge: { agent: drone1 }
operators:
  sim:
    op: sim
    machine: edge
    inputs: { command: arbiter/command, episode: arbiter/episode }
    params: { world: configs/worlds/goto-tag.yaml, spawn_set: eval, seed: 3, command_timeout_s: 0.1, land_timeout_s: 2.0 }
  apriltag:
    op: apriltag
    machine: edge
    inputs: { image: sim/image }
  policy:
    op: policy
    machine: edge
    inputs: { features: apriltag/features }
    params: { model: policies/goto-tag.onnx }
  expert:
    op: expert
    machine: gcs
    inputs: { pose: sim/pose, target: sim/target, obstacle: sim/obstacle, episode: arbiter/episode }
    params: { seed: 1 }
  task:
    op: task
    inputs: { episode: arbiter/episode, features: apriltag/features, state: sim/state }
  arbiter:
    op: arbiter
    critical: true
    inputs: { human: expert/human, policy: policy/action, vehicle: sim/state, task: task/status }
    params: { episode_kind: rollout, auto_start_s: 0.5 }
"#,
    )
}

/// The pid `up` printed for an operator on the edge: `drone1 | started 'sim' (pid N)`.
fn remote_pid(up: &mut Collected, operator: &str) -> u32 {
    up.pid_after(&format!("drone1 | started '{operator}'"), WAIT)
}

/// Waits until the policy flies the vehicle, mid-episode, under the arbiter's commands (the
/// first episode may end at once while the policy's first actions are on their way).
fn wait_mid_flight(up: &mut Collected) {
    up.wait_for("episode 2 (rollout) started", WAIT);
    up.wait_for_new("→ autonomous", WAIT);
}

/// Asserts from the sim's own log on the edge (its ground truth) that after `cut` it hovered
/// within 0.5 s and began landing after its `land_timeout_s`, and says when.
fn assert_fails_safe(sim_log: &Path, cut: SystemTime, what: &str) {
    let after_cut = |needle: &str| {
        let stamp = wait_in_file(sim_log, needle, cut, Duration::from_secs(10));
        stamp.duration_since(cut).unwrap_or_default()
    };
    let to_hover = after_cut("no command for 0.1 s: hovering");
    let to_land = after_cut("no command for 2.0 s: landing");
    eprintln!("{what}: hovering after {to_hover:?}, landing after {to_land:?}");
    assert!(
        to_hover <= Duration::from_millis(500),
        "{what}: hovered {to_hover:?} after the cut"
    );
    assert!(
        to_land >= LAND_AFTER - Duration::from_millis(100)
            && to_land <= LAND_AFTER + Duration::from_millis(600),
        "{what}: landed {to_land:?} after the cut (land_timeout_s {LAND_AFTER:?})"
    );
}

#[test]
fn a_flow_flies_across_two_hosts_and_the_edge_fails_safe_alone() {
    let Some(hosts) = TwoHosts::new("two-hosts") else {
        return;
    };
    let mut agent = hosts.agent();

    // 1. The flow flies across the two hosts: three episodes of the shipped policy.
    let mut up = hosts.up(&["--episodes", "3", "--timeout", "150"]);
    let sim = remote_pid(&mut up, "sim");
    up.wait_for("drone1/sim |", WAIT);
    // The episodes complete, commanded across the link.
    let status = up.wait_exit(Duration::from_secs(200));
    let output = up.output();
    assert!(status.success(), "{output}");
    let (summary, total, successes) = episode_summary(&output);
    assert_eq!(total, 3, "{summary}");
    assert!(
        successes >= 1,
        "the policy on the edge never reached the tag: {summary}"
    );
    assert!(
        output.contains("drone1 | 'sim' stopped"),
        "the remote operators are stopped by up, in order:\n{output}"
    );
    wait_all_gone(&[sim], Duration::from_secs(20));

    // 2. With the flow running again: a second up, the agent's refusals, then SIGKILL of the
    // agent, which leaves no operator process on the edge.
    let mut up = hosts.up(&["--timeout", "120"]);
    let mut pids: Vec<u32> = EDGE_OPERATORS
        .iter()
        .map(|op| remote_pid(&mut up, op))
        .collect();
    up.wait_for("drone1/policy |", WAIT);
    let first_up = up.pid();

    // A second up of the running flow, from the other machine, is refused within seconds.
    let started = Instant::now();
    let mut second = hosts.net.edge.start(
        &bin(),
        &[
            "up",
            &hosts.file,
            "--port",
            "7460",
            "--connect",
            "tcp/127.0.0.1:7450",
        ],
        &[("HITL_LOG_DIR", hosts.edge_logs.to_str().unwrap())],
    );
    let status = second.wait_exit(Duration::from_secs(30));
    let text = second.output();
    assert!(!status.success(), "the second up ran:\n{text}");
    assert!(
        started.elapsed() < Duration::from_secs(15),
        "refused only after {:?}",
        started.elapsed()
    );
    assert!(
        text.contains("flow 'two-hosts' is already running: `hitl-flow up` on host")
            && text.contains(&format!("pid {first_up}")),
        "{text}"
    );
    assert!(!text.contains("started '"), "it started something:\n{text}");

    // The agent refuses a non-owner, another protocol and a kind it lacks.
    let mut probe = hosts.net.edge.start(
        &python(),
        &["-c", PROBE, "tcp/127.0.0.1:7450", &PROTOCOL.to_string()],
        &[],
    );
    assert!(probe.wait_exit(WAIT).success(), "{}", probe.output());
    let answers = probe.output();
    assert!(
        answers.contains("intruder: ok=False agent 'drone1' refuses to start flow 'two-hosts': `up` intruder-1 does not own it"),
        "{answers}"
    );
    assert!(
        answers.contains(&format!(
            "protocol: ok=False agent 'drone1' speaks protocol {PROTOCOL}"
        )) && answers.contains("this up speaks protocol 999 (hitl-flow 9.9.9)"),
        "{answers}"
    );
    assert!(
        answers.contains("kind: ok=False operator 'x': kind 'warp-drive' is not built into the hitl-flow of agent 'drone1'"),
        "{answers}"
    );

    pids.extend(children_of(agent.pid()));
    pids.sort_unstable();
    pids.dedup();
    assert!(pids.len() >= 3, "the agent's operators: {pids:?}");
    agent.signal(libc::SIGKILL);
    let _ = agent.child.wait();
    wait_all_gone(&pids, Duration::from_secs(20));
    drop(up);

    // 3. A silent cut mid-flight: the edge's sim hovers within 0.5 s and lands after its hold,
    // on its own; the agent sees its owner gone and stops the operators in order after the hold.
    let mut agent = hosts.agent();
    let mut up = hosts.up(&["--timeout", "120"]);
    let sim = remote_pid(&mut up, "sim");
    wait_mid_flight(&mut up);
    let cut = SystemTime::now();
    hosts.net.gcs.link_down();
    assert_fails_safe(&hosts.edge_log("sim.log"), cut, "silent cut");
    agent.wait_for("the owner of flow 'two-hosts'", Duration::from_secs(30));
    agent.wait_for("did not come back within", Duration::from_secs(30));
    agent.wait_for(
        "flow 'two-hosts' has no more operators on this machine",
        Duration::from_secs(60),
    );
    assert!(
        !is_alive(sim),
        "the agent ended the flow, but its sim lives on"
    );
}

#[test]
fn killing_the_gcs_mid_flight_makes_the_edge_hover_land_and_stop_its_operators() {
    let Some(hosts) = TwoHosts::new("loud-cut") else {
        return;
    };
    let mut agent = hosts.agent();
    let mut up = hosts.up(&["--timeout", "120"]);
    let mut edge_pids: Vec<u32> = EDGE_OPERATORS
        .iter()
        .map(|op| remote_pid(&mut up, op))
        .collect();
    let gcs_pids: Vec<u32> = GCS_OPERATORS
        .iter()
        .map(|op| up.pid_after(&format!("hitl-flow | started '{op}'"), WAIT))
        .collect();
    wait_mid_flight(&mut up);
    edge_pids.extend(children_of(agent.pid()));
    edge_pids.sort_unstable();
    edge_pids.dedup();

    // The whole GCS side dies at once by SIGKILL: its `up` (the agent's peer, holding the
    // flow's owner token) and its operators (the arbiter's command stream), so the edge's
    // connections are closed under it instead of going quiet. All are stopped first, so that
    // none reacts to another's death in the moment between the kills (the real-time arbiter
    // would end the episode when the human goes; `up` would restart or stop operators).
    let cut = SystemTime::now();
    let all: Vec<u32> = [up.pid()]
        .into_iter()
        .chain(gcs_pids.iter().copied())
        .collect();
    for signal in [libc::SIGSTOP, libc::SIGKILL] {
        for pid in &all {
            send_signal(*pid, signal);
        }
    }
    let status = up.wait_exit(Duration::from_secs(10));
    assert_eq!(status.signal(), Some(libc::SIGKILL), "{}", up.output());
    wait_all_gone(&gcs_pids, Duration::from_secs(5));

    assert_fails_safe(&hosts.edge_log("sim.log"), cut, "loud cut");

    // The agent hears of it from the closed connection, before Zenoh's 2 s lease would tell.
    let agent_log = hosts.edge_log("hitl-flow.log");
    let since_cut = |stamp: SystemTime| stamp.duration_since(cut).unwrap_or_default();
    let gone = since_cut(wait_in_file(
        &agent_log,
        "the owner of flow 'two-hosts' (`up` ",
        cut,
        Duration::from_secs(10),
    ));
    let stopping = since_cut(wait_in_file(
        &agent_log,
        &format!(
            "did not come back within {:.1} s: stopping",
            AGENT_HOLD.as_secs_f64()
        ),
        cut,
        AGENT_HOLD + Duration::from_secs(10),
    ));
    eprintln!("loud cut: the agent saw its owner gone after {gone:?}, stopped the flow after {stopping:?}");
    assert!(
        gone < Duration::from_millis(1500),
        "the agent saw its owner gone {gone:?} after the kill"
    );
    assert!(
        stopping >= AGENT_HOLD,
        "the agent stopped the flow {stopping:?} after the kill, before its {AGENT_HOLD:?} hold"
    );
    agent.wait_for(
        "flow 'two-hosts' has no more operators on this machine",
        Duration::from_secs(60),
    );
    let left: Vec<u32> = edge_pids.iter().copied().filter(|p| is_alive(*p)).collect();
    assert!(
        left.is_empty(),
        "operator processes left on the edge after the agent stopped the flow: {left:?} (of {edge_pids:?})"
    );
    assert_eq!(
        children_of(agent.pid()),
        Vec::<u32>::new(),
        "the agent's children"
    );
    assert!(
        agent.child.try_wait().unwrap().is_none(),
        "the agent itself must stay up for the next flow:\n{}",
        agent.output()
    );
}

#[test]
fn the_flow_flies_over_a_link_with_delay_and_loss_where_netem_exists() {
    const NETEM: [&str; 5] = ["delay", "50ms", "20ms", "loss", "5%"];
    let Some(hosts) = TwoHosts::new("netem") else {
        return;
    };
    // Both ends: each direction of the link is delayed and lossy.
    for host in [&hosts.net.gcs, &hosts.net.edge] {
        match host.netem(&NETEM) {
            Ok(Netem::Applied) => {}
            Ok(Netem::Absent(reason)) => {
                eprintln!(
                    "NETEM ABSENT: this kernel has no netem qdisc ({reason}). SKIPPED: flying the \
                     two-hosts flow over `netem {}` on both ends of the link; nothing else of \
                     this test ran",
                    NETEM.join(" ")
                );
                return;
            }
            Err(e) => panic!("netem is there but could not be put on the link: {e}"),
        }
    }
    let shaped = format!(
        "gcs `{}`, edge `{}`",
        hosts.net.gcs.qdisc(),
        hosts.net.edge.qdisc()
    );
    assert!(
        shaped.matches("qdisc netem").count() == 2,
        "the link is not shaped as asked: {shaped}"
    );
    eprintln!("netem: {shaped}");

    let _agent = hosts.agent();
    let mut up = hosts.up(&["--episodes", "3", "--timeout", "100"]);
    let status = up.wait_exit(Duration::from_secs(150));
    let output = up.output();
    assert!(
        status.success(),
        "over {shaped}, up ended with {status}:\n{output}"
    );
    let (summary, total, successes) = episode_summary(&output);
    eprintln!("netem flight: {summary}");
    assert!(
        successes >= 1,
        "over {shaped}, the policy on the edge reached the tag in none of {total} episodes: {summary}"
    );
}

/// Start requests a Python Zenoh client sends the agent from the edge: one from a GCS that does
/// not own the flow, one of another protocol, one of a kind the agent lacks. Each answer as a
/// line `NAME: ok=BOOL message`.
const PROBE: &str = r#"
import json, sys, zenoh
conf = zenoh.Config.from_json5(json.dumps({"mode": "client", "connect": {"endpoints": [sys.argv[1]]},
    "scouting": {"multicast": {"enabled": False}}}))
s = zenoh.open(conf)
PROTOCOL = int(sys.argv[2])
# A flow this probe owns, so only the kind is wrong in the last request. No wait: the token is
# declared before the requests on the same link, so it reaches the agent first.
token = s.liveliness().declare_token("hitl/probe/@up/probe-1")
def op(kind):
    return {"id": "x", "exec": {"builtin": kind}, "env": {}, "restart": {"policy": "never", "max_restarts": 0, "backoff_ms": 0},
            "critical": False, "realtime": False,
            "wiring": {"flow": "probe", "operator": "x", "inputs": {}, "outputs": {}, "params": {}, "zenoh": {}}}
requests = {
    "intruder": {"protocol": PROTOCOL, "version": "0.1.0", "flow": "two-hosts", "owner": "intruder-1", "nonce": "1", "grace_ms": 1000, "operators": []},
    "protocol": {"protocol": 999, "version": "9.9.9", "flow": "two-hosts", "owner": "intruder-1"},
    "kind": {"protocol": PROTOCOL, "version": "0.1.0", "flow": "probe", "owner": "probe-1", "nonce": "2", "grace_ms": 1000, "operators": [op("warp-drive")]},
}
for name, request in requests.items():
    answered = False
    for reply in s.get("hitl/@agent/drone1/start", payload=json.dumps(request), timeout=10.0):
        answer = json.loads(reply.ok.payload.to_string())
        print(f"{name}: ok={answer['ok']} {answer['message']}", flush=True)
        answered = True
    if not answered:
        print(f"{name}: no answer", flush=True)
"#;

/// A secured flow across the two hosts (docs/security.md): every link mutual TLS with the lab's
/// certificates, and only the GCS's certificate commands. Another lab certificate on the drone's
/// side of the link cannot stop the flight; the GCS's can.
#[test]
fn a_secured_flow_flies_across_two_hosts_and_only_its_ground_station_commands() {
    let Some(hosts) = TwoHosts::new("two-hosts-secured") else {
        return;
    };
    let dir = Path::new(&hosts.file).parent().unwrap().to_owned();
    for args in [
        &["init", "--dir", "lab"][..],
        &["issue", "gcs", "drone1", "intruder", "--dir", "lab"],
    ] {
        let out = std::process::Command::new(bin())
            .arg("certs")
            .args(args)
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", output_text(&out));
    }
    let cert = |name: &str| dir.join("lab").join(name).display().to_string();
    let _agent = hosts.agent_with(&["--tls", &cert("drone1"), "--allow-gcs", "gcs"]);
    let mut up = hosts.up(&["--tls", &cert("gcs"), "--timeout", "150"]);
    remote_pid(&mut up, "sim");
    up.wait_for("success after", Duration::from_secs(120));

    // From the drone's side, a valid lab certificate that is not the flow's ground station: it
    // joins and sees the flow (so what follows is denied, not unreachable)...
    let mut look = hosts.net.edge.start(
        &bin(),
        &[
            "ps",
            "--tls",
            &cert("intruder"),
            "--connect",
            &hosts.agent_at,
        ],
        &[],
    );
    assert!(look.wait_exit(WAIT).success(), "{}", look.output());
    assert!(look.output().contains("two-hosts"), "{}", look.output());
    // ...but its e-stop reaches no operator.
    let mut intruder = hosts.net.edge.start(
        &bin(),
        &[
            "estop",
            "two-hosts",
            "--timeout",
            "2",
            "--tls",
            &cert("intruder"),
            "--connect",
            &hosts.agent_at,
        ],
        &[],
    );
    let status = intruder.wait_exit(WAIT);
    assert!(
        !status.success(),
        "another machine's certificate e-stopped the flow:\n{}",
        intruder.output()
    );
    assert!(
        !up.output().contains("→ e_stop"),
        "the arbiter obeyed another machine's e-stop:\n{}",
        up.output()
    );
    // The ground station's own e-stop, from the GCS, is obeyed on both sides of the link.
    let mut owner =
        hosts
            .net
            .gcs
            .start(&bin(), &["estop", "two-hosts", "--tls", &cert("gcs")], &[]);
    let status = owner.wait_exit(WAIT);
    let text = owner.output();
    assert!(status.success(), "the owner's e-stop failed:\n{text}");
    assert!(text.contains("sim") && text.contains("arbiter"), "{text}");
    up.wait_for("→ e_stop", Duration::from_secs(5));
    up.signal(libc::SIGINT);
    assert!(up.wait_exit(WAIT).success(), "{}", up.output());
}

/// `check` from the GCS asks the agent whether it could run the edge's operators: yes for the
/// flow as it is; no, naming the agent and the file, for a world that exists only on the GCS.
#[test]
fn check_asks_the_agent_what_it_could_run() {
    let Some(hosts) = TwoHosts::new("two-hosts-check") else {
        return;
    };
    let _agent = hosts.agent();
    let check = |file: &str| {
        let mut check =
            hosts
                .net
                .gcs
                .start(&bin(), &["check", file, "--connect", &hosts.agent_at], &[]);
        let status = check.wait_exit(WAIT);
        (status.success(), check.output())
    };
    let (ok, text) = check(&hosts.file);
    assert!(
        ok && text.contains("machine 'edge': sim, apriltag, policy can run on agent 'drone1'")
            && text.contains(": ok (flow"),
        "{text}"
    );
    let dir = Path::new(&hosts.file).parent().unwrap();
    std::fs::copy(
        repo().join("configs/worlds/goto-tag.yaml"),
        dir.join("gcs-only-world.yaml"),
    )
    .unwrap();
    let text = std::fs::read_to_string(&hosts.file)
        .unwrap()
        .replace("configs/worlds/goto-tag.yaml", "gcs-only-world.yaml");
    let elsewhere = write(dir, "world-elsewhere.yaml", &text);
    let (ok, text) = check(elsewhere.to_str().unwrap());
    assert!(
        !ok && !text.contains(": ok (flow"),
        "a world missing on the edge passed the agent's check:\n{text}"
    );
    assert!(
        text.contains("machine 'edge' (agent 'drone1')")
            && text.contains("operator 'sim' (kind 'sim') cannot run on agent 'drone1'")
            && text.contains("gcs-only-world.yaml"),
        "{text}"
    );
}
