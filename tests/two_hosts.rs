//! One flow, two machines: two network namespaces joined by a veth pair stand for the ground
//! station ("gcs", 10.77.0.1) and the drone's companion computer ("edge", 10.77.0.2). The agent
//! runs on the edge, `up` on the GCS, and the sim goto-tag flow flies across them with the sim,
//! the AprilTag detector and the policy on the edge. Then: a second `up` of the running flow
//! from the edge is refused naming the first; the agent refuses a start from a non-owner, from
//! another protocol and of a kind it lacks; a silent cut of the link makes the edge's sim hover
//! within 0.5 s and land after its hold, on its own; killing the agent with SIGKILL leaves no
//! operator process of the edge behind.
//!
//! Needs root (`ip netns`); without it the test says why and passes without running.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    io::{BufRead, BufReader},
    path::{Path, PathBuf},
    process::{Child, Command, ExitStatus, Stdio},
    sync::mpsc::{self, Receiver},
    time::{Duration, Instant, SystemTime},
};

use hitl_flow_e2e::*;

const EDGE_IP: &str = "10.77.0.2";
const AGENT_PORT: u16 = 7451;
const WAIT: Duration = Duration::from_secs(60);

/// Two namespaces and the veth pair between them, removed again when dropped (also when the
/// test fails).
struct Net {
    gcs: String,
    edge: String,
    gcs_link: String,
}

impl Net {
    /// `None` (with the reason) where namespaces cannot be made here.
    fn new() -> Result<Net, String> {
        let tag = std::process::id() % 100_000;
        let net = Net {
            gcs: format!("hitl-gcs-{tag}"),
            edge: format!("hitl-edge-{tag}"),
            gcs_link: format!("hg{tag}"),
        };
        let edge_link = format!("he{tag}");
        ip(&["netns", "add", &net.gcs])?;
        ip(&["netns", "add", &net.edge])?;
        for args in [
            vec![
                "link",
                "add",
                &net.gcs_link,
                "type",
                "veth",
                "peer",
                "name",
                &edge_link,
            ],
            vec!["link", "set", &net.gcs_link, "netns", &net.gcs],
            vec!["link", "set", &edge_link, "netns", &net.edge],
            vec![
                "-n",
                &net.gcs,
                "addr",
                "add",
                "10.77.0.1/24",
                "dev",
                &net.gcs_link,
            ],
            vec![
                "-n",
                &net.edge,
                "addr",
                "add",
                "10.77.0.2/24",
                "dev",
                &edge_link,
            ],
            vec!["-n", &net.gcs, "link", "set", "lo", "up"],
            vec!["-n", &net.edge, "link", "set", "lo", "up"],
            vec!["-n", &net.gcs, "link", "set", &net.gcs_link, "up"],
            vec!["-n", &net.edge, "link", "set", &edge_link, "up"],
        ] {
            ip(&args)
                .map_err(|e| panic!("setting up the namespaces: {e}"))
                .ok();
        }
        Ok(net)
    }
}

impl Drop for Net {
    fn drop(&mut self) {
        // Deleting a namespace deletes the veth end in it, and with it the pair.
        let _ = ip(&["netns", "del", &self.gcs]);
        let _ = ip(&["netns", "del", &self.edge]);
    }
}

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("cannot run `ip`: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`ip {}`: {}",
            args.join(" "),
            output_text(&out).trim()
        ))
    }
}

/// A `hitl-flow` (or other) command running inside a namespace, its output collected.
struct InNs {
    child: Child,
    lines: Receiver<String>,
    seen: Vec<String>,
}

impl InNs {
    fn start(ns: &str, program: &Path, args: &[&str], envs: &[(&str, &str)]) -> InNs {
        let mut child = Command::new("ip")
            .args(["netns", "exec", ns])
            .arg(program)
            .args(args)
            .env("NO_COLOR", "1")
            .envs(envs.iter().copied())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Unbounded: a full channel would stall the process under test.
        #[allow(clippy::disallowed_methods, reason = "see above")]
        let (tx, lines) = mpsc::channel();
        let label = ns.split('-').nth(1).unwrap_or(ns).to_owned();
        for stream in [
            Box::new(child.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
            Box::new(child.stderr.take().unwrap()),
        ] {
            let (tx, label) = (tx.clone(), label.clone());
            std::thread::Builder::new()
                .name("ns-output".into())
                .spawn(move || {
                    for line in BufReader::new(stream).lines().map_while(Result::ok) {
                        eprintln!("  {label} | {line}");
                        let _ = tx.send(line);
                    }
                })
                .unwrap();
        }
        InNs {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    fn wait_for(&mut self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        if let Some(line) = self.seen.iter().find(|l| l.contains(needle)) {
            return line.clone();
        }
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if line.contains(needle) {
                        return line;
                    }
                }
                Err(_) => panic!(
                    "no line containing {needle:?} within {timeout:?}; output:\n{}",
                    self.seen.join("\n")
                ),
            }
        }
    }

    /// Like [`InNs::wait_for`], for a line that has not been seen yet.
    fn wait_for_new(&mut self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if line.contains(needle) {
                        return line;
                    }
                }
                Err(_) => panic!(
                    "no new line containing {needle:?} within {timeout:?}; output:\n{}",
                    self.seen.join("\n")
                ),
            }
        }
    }

    fn wait_exit(&mut self, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) {
                    self.seen.push(line);
                }
                return status;
            }
            match self.lines.recv_timeout(Duration::from_millis(20)) {
                Ok(line) => self.seen.push(line),
                Err(_) if Instant::now() > deadline => panic!(
                    "did not exit within {timeout:?}; output:\n{}",
                    self.seen.join("\n")
                ),
                Err(_) => {}
            }
        }
    }

    /// The pid an `up` printed for a remote operator: `drone1 | started 'sim' (pid N)`.
    fn remote_pid(&mut self, operator: &str) -> u32 {
        let line = self.wait_for(&format!("drone1 | started '{operator}' (pid "), WAIT);
        line.rsplit("(pid ")
            .next()
            .unwrap()
            .trim_end_matches(')')
            .parse()
            .unwrap()
    }

    fn output(&self) -> String {
        self.seen.join("\n")
    }
}

impl Drop for InNs {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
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

/// Processes whose parent is `pid` (an agent's operators).
fn children_of(pid: u32) -> Vec<u32> {
    let mut children = Vec::new();
    for entry in std::fs::read_dir("/proc").unwrap().flatten() {
        let Ok(child) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{child}/stat")) else {
            continue;
        };
        // pid (comm) state ppid ...
        let ppid = stat
            .rsplit(')')
            .next()
            .and_then(|rest| rest.split_whitespace().nth(1))
            .and_then(|p| p.parse::<u32>().ok());
        if ppid == Some(pid) {
            children.push(child);
        }
    }
    children
}

/// Start requests a Python Zenoh client sends the agent from the edge: one from a GCS that does
/// not own the flow, one of another protocol, one of a kind the agent lacks. Each answer as a
/// line `NAME: ok=BOOL message`.
const PROBE: &str = r#"
import json, sys, time, zenoh
conf = zenoh.Config.from_json5(json.dumps({"mode": "client", "connect": {"endpoints": [sys.argv[1]]},
    "scouting": {"multicast": {"enabled": False}}}))
s = zenoh.open(conf)
# A flow this probe owns, so only the kind is wrong in the last request.
token = s.liveliness().declare_token("hitl/probe/@up/probe-1")
time.sleep(0.5)
def op(kind):
    return {"id": "x", "exec": {"builtin": kind}, "env": {}, "restart": {"policy": "never", "max_restarts": 0, "backoff_ms": 0},
            "critical": False, "realtime": False,
            "wiring": {"flow": "probe", "operator": "x", "inputs": {}, "outputs": {}, "params": {}, "zenoh": {}}}
requests = {
    "intruder": {"protocol": 1, "version": "0.1.0", "flow": "two-hosts", "owner": "intruder-1", "grace_ms": 1000, "operators": []},
    "protocol": {"protocol": 999, "version": "9.9.9", "flow": "two-hosts", "owner": "intruder-1"},
    "kind": {"protocol": 1, "version": "0.1.0", "flow": "probe", "owner": "probe-1", "grace_ms": 1000, "operators": [op("warp-drive")]},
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

/// `2026-12-15T03:48:13.182Z text` (a log file's line) → its time.
fn stamped(line: &str) -> Option<SystemTime> {
    humantime::parse_rfc3339(line.split_once(' ')?.0).ok()
}

/// Waits for a line containing `needle` in `file` (a log file being written) stamped at or
/// after `since`; returns its stamp.
fn wait_in_file(file: &Path, needle: &str, since: SystemTime, timeout: Duration) -> SystemTime {
    let deadline = Instant::now() + timeout;
    loop {
        let text = std::fs::read_to_string(file).unwrap_or_default();
        let found = text
            .lines()
            .filter(|l| l.contains(needle))
            .filter_map(stamped)
            .find(|stamp| *stamp >= since);
        if let Some(stamp) = found {
            return stamp;
        }
        assert!(
            Instant::now() < deadline,
            "no line containing {needle:?} in {} within {timeout:?} of the cut:\n{text}",
            file.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_flow_flies_across_two_hosts_and_the_edge_fails_safe_alone() {
    let dir = temp_dir("two-hosts");
    let net = match Net::new() {
        Ok(net) => net,
        Err(reason) => {
            eprintln!("SKIPPED two_hosts: network namespaces are not available here ({reason}); run as root with iproute2");
            return;
        }
    };
    let file = flow(&dir);
    let file = file.to_str().unwrap();
    let edge_logs = dir.join("edge-logs");
    let gcs_logs = dir.join("gcs-logs");
    let listen = format!("tcp/{EDGE_IP}:{AGENT_PORT}");
    let agent_at = format!("tcp/{EDGE_IP}:{AGENT_PORT}");
    let mut agent = InNs::start(
        &net.edge,
        &bin(),
        &[
            "agent",
            "--name",
            "drone1",
            "--root",
            repo().to_str().unwrap(),
            "--listen",
            &listen,
        ],
        &[("HITL_LOG_DIR", edge_logs.to_str().unwrap())],
    );
    agent.wait_for("agent 'drone1' (protocol 1", WAIT);

    // 1. The flow flies across the two hosts: three episodes of the shipped policy.
    let mut up = InNs::start(
        &net.gcs,
        &bin(),
        &[
            "up",
            file,
            "--connect",
            &agent_at,
            "--episodes",
            "3",
            "--timeout",
            "150",
        ],
        &[("HITL_LOG_DIR", gcs_logs.to_str().unwrap())],
    );
    let sim = up.remote_pid("sim");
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
    let mut up = InNs::start(
        &net.gcs,
        &bin(),
        &["up", file, "--connect", &agent_at, "--timeout", "120"],
        &[("HITL_LOG_DIR", gcs_logs.to_str().unwrap())],
    );
    let mut pids: Vec<u32> = ["sim", "apriltag", "policy"]
        .iter()
        .map(|op| up.remote_pid(op))
        .collect();
    up.wait_for("drone1/policy |", WAIT);
    let first_up = up.child.id();

    // A second up of the running flow, from the other machine, is refused within seconds.
    let started = Instant::now();
    let mut second = InNs::start(
        &net.edge,
        &bin(),
        &[
            "up",
            file,
            "--port",
            "7460",
            "--connect",
            &format!("tcp/127.0.0.1:{}", 7450),
        ],
        &[("HITL_LOG_DIR", edge_logs.to_str().unwrap())],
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
    let mut probe = InNs::start(
        &net.edge,
        &python(),
        &["-c", PROBE, "tcp/127.0.0.1:7450"],
        &[],
    );
    assert!(probe.wait_exit(WAIT).success(), "{}", probe.output());
    let answers = probe.output();
    assert!(
        answers.contains("intruder: ok=False agent 'drone1' refuses to start flow 'two-hosts' for 'intruder-1', which does not own it"),
        "{answers}"
    );
    assert!(
        answers.contains("protocol: ok=False agent 'drone1' speaks protocol 1")
            && answers.contains("this up speaks protocol 999 (hitl-flow 9.9.9)"),
        "{answers}"
    );
    assert!(
        answers.contains("kind: ok=False operator 'x': kind 'warp-drive' is not built into the hitl-flow of agent 'drone1'"),
        "{answers}"
    );

    pids.extend(children_of(agent.child.id()));
    pids.sort_unstable();
    pids.dedup();
    assert!(pids.len() >= 3, "the agent's operators: {pids:?}");
    send_signal(agent.child.id(), libc::SIGKILL);
    let _ = agent.child.wait();
    wait_all_gone(&pids, Duration::from_secs(20));
    drop(up);

    // 3. A silent cut mid-flight: the edge's sim hovers within 0.5 s and lands after its hold,
    // on its own; the agent sees its owner gone and stops the operators in order after the hold.
    let mut agent = InNs::start(
        &net.edge,
        &bin(),
        &[
            "agent",
            "--name",
            "drone1",
            "--root",
            repo().to_str().unwrap(),
            "--listen",
            &listen,
        ],
        &[("HITL_LOG_DIR", edge_logs.to_str().unwrap())],
    );
    agent.wait_for("agent 'drone1' (protocol 1", WAIT);
    let mut up = InNs::start(
        &net.gcs,
        &bin(),
        &["up", file, "--connect", &agent_at, "--timeout", "120"],
        &[("HITL_LOG_DIR", gcs_logs.to_str().unwrap())],
    );
    let sim = up.remote_pid("sim");
    // Mid-episode, the policy flying under the arbiter's commands (the first episode may end at
    // once while the policy's first actions are on their way).
    up.wait_for("episode 2 (rollout) started", WAIT);
    up.wait_for_new("→ autonomous", WAIT);
    let cut = SystemTime::now();
    ip(&["-n", &net.gcs, "link", "set", &net.gcs_link, "down"]).unwrap();
    let sim_log = edge_logs.join("two-hosts/latest/sim.log");
    let after_cut = |needle: &str| wait_in_file(&sim_log, needle, cut, Duration::from_secs(10));
    let hovered = after_cut("hovering");
    let landed = after_cut("landing");
    let to_hover = hovered.duration_since(cut).unwrap_or_default();
    let to_land = landed.duration_since(cut).unwrap_or_default();
    eprintln!("silent cut: hovering after {to_hover:?}, landing after {to_land:?}");
    assert!(
        to_hover <= Duration::from_millis(500),
        "hovered {to_hover:?} after the cut"
    );
    assert!(
        to_land >= Duration::from_millis(1900) && to_land <= Duration::from_millis(2600),
        "landed {to_land:?} after the cut (land_timeout_s 2.0)"
    );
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
    drop(up);
    drop(agent);
    drop(net);
}
