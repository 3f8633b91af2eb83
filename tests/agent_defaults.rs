//! The agent's defaults (docs/security.md, "The agent"), with the real binary and real Zenoh on
//! one machine: `up --connect` reaches an agent listening on loopback.
//!
//! - A plain agent does not start: without --tls it needs --insecure, and then an explicit
//!   --listen or --connect.
//! - An open agent refuses `run: [sh, -c, "id > pwned.txt"]` unless sh is allowed: `up` exits
//!   non-zero naming the operator, the program and how to allow it, the agent says the same,
//!   and nothing ran. With `--allow-program sh` the same operator runs.
//! - An allowed interpreter runs a script under the root, not code given with `-c`.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    path::{Path, PathBuf},
    process::Command,
    time::Duration,
};

use hitl_flow_e2e::{events::UpEvents, *};

const WAIT: Duration = Duration::from_secs(60);

/// One test's agent root (the operators' working directory), its logs and where it listens.
struct Lab {
    dir: PathBuf,
    root: PathBuf,
    agent: &'static str,
    listen: String,
}

impl Lab {
    fn new(test: &str, agent: &'static str) -> Lab {
        let dir = temp_dir(&format!("agent-defaults-{test}"));
        let root = dir.join("root");
        std::fs::create_dir_all(&root).unwrap();
        Lab {
            root: root.canonicalize().unwrap(),
            dir,
            agent,
            listen: format!("tcp/127.0.0.1:{}", free_port()),
        }
    }

    /// `hitl-flow agent --insecure --listen LOOPBACK --root ROOT ARGS`, once it serves.
    fn agent(&self, args: &[&str]) -> Collected {
        let mut all = vec![
            "--insecure",
            "--listen",
            &self.listen,
            "--root",
            self.root.to_str().unwrap(),
        ];
        all.extend_from_slice(args);
        start_agent(self.agent, &all, &self.dir.join("edge-logs"))
    }

    /// A flow `name` whose one operator, `pwn`, runs `run` on this lab's agent. Written under
    /// the root, so a script named relative to it is found beside the flow file too (`up`
    /// checks the file before it asks the agent).
    fn flow(&self, name: &str, run: &str) -> PathBuf {
        write(
            &self.root,
            &format!("{name}.yaml"),
            &format!(
                "name: {name}\nmachines: {{ edge: {{ agent: {agent} }} }}\noperators:\n  \
                 pwn: {{ run: {run}, machine: edge, outputs: {{ tick: Tick }} }}\n",
                agent = self.agent
            ),
        )
    }

    /// `up FLOW --connect AGENT --events json`.
    fn up(&self, flow: &Path) -> UpEvents {
        let logs = self.dir.join("gcs-logs");
        UpEvents::start(&[
            "up",
            flow.to_str().unwrap(),
            "--connect",
            &self.listen,
            "--timeout",
            "60",
            "--log-dir",
            logs.to_str().unwrap(),
        ])
    }

    /// Runs `flow` and expects the agent to refuse it: `up` fails before the flow starts,
    /// saying `refusal`, and the agent logs the same; nothing of it runs on the agent.
    fn refused(&self, agent: &mut Collected, flow: &Path, refusal: &str) {
        let mut up = self.up(flow);
        let status = up.wait_exit(WAIT);
        let output = up.output();
        assert!(
            !status.success(),
            "up of a refused flow: {status}\n{output}"
        );
        assert!(
            !up.seen
                .iter()
                .any(|e| matches!(e, events::FlowEvent::FlowStarted { .. })),
            "a refused flow started: {:#?}",
            up.seen
        );
        assert!(output.contains(refusal), "{output}");
        agent.wait_for(&format!("refused a start: {refusal}"), WAIT);
        assert!(
            children_of(agent.pid()).is_empty(),
            "the agent runs something"
        );
    }
}

/// Waits for `up`'s `flow_started`, after which it handles SIGINT.
fn flow_started(up: &mut UpEvents) {
    up.wait("flow_started", WAIT, |e| {
        matches!(e, events::FlowEvent::FlowStarted { .. })
    });
}

#[test]
fn a_plain_agent_does_not_start_without_insecure() {
    let run = |args: &[&str]| {
        let mut agent = Collected::spawn(
            Command::new(bin())
                .args(args)
                .env("HITL_ROUTER_PORT", free_port().to_string())
                .env_remove("HITL_TLS"),
            "agent ",
        );
        let status = agent.wait_exit(WAIT);
        (status, agent.output())
    };
    let (status, output) = run(&["agent", "--name", "drone9"]);
    assert!(!status.success(), "{output}");
    for needed in ["--tls", "--insecure", "hitl-flow certs", "docs/security.md"] {
        assert!(output.contains(needed), "no {needed}: {output}");
    }
    // Open, it listens only where told: there is no default address.
    let (status, output) = run(&["agent", "--name", "drone9", "--insecure"]);
    assert!(!status.success(), "{output}");
    assert!(output.contains("--insecure needs --listen"), "{output}");
}

#[test]
fn an_open_agent_refuses_a_program_it_does_not_allow() {
    let lab = Lab::new("refuse", "drone9");
    let mut agent = lab.agent(&[]);
    agent.wait_for("WARN agent 'drone9' is --insecure", WAIT);
    let flow = lab.flow("pwn", r#"[sh, -c, "id > pwned.txt"]"#);
    lab.refused(
        &mut agent,
        &flow,
        "operator 'pwn': agent 'drone9' does not allow program 'sh'",
    );
    assert!(
        agent.output().contains("--allow-program"),
        "{}",
        agent.output()
    );
    assert!(
        !lab.root.join("pwned.txt").exists(),
        "the refused program ran"
    );
}

#[test]
fn an_allowed_program_runs() {
    let lab = Lab::new("allowed", "drone8");
    let _agent = lab.agent(&["--allow-program", "sh"]);
    // The same program; it then becomes a node (a ticker of the agent's own hitl-flow, which
    // reads the wiring sh passes on) so `up` sees it on the network.
    let flow = lab.flow(
        "pwn-allowed",
        &format!(
            r#"[sh, -c, 'id > pwned.txt && exec "$0" op ticker', {}]"#,
            bin().display()
        ),
    );
    let mut up = lab.up(&flow);
    up.ready("pwn", WAIT);
    // `up` handles Ctrl-C once the flow has started; the remote operator can be ready first.
    flow_started(&mut up);
    let written = std::fs::read_to_string(lab.root.join("pwned.txt")).unwrap();
    assert!(written.contains("uid="), "{written}");
    up.signal(libc::SIGINT);
    let status = up.wait_exit(WAIT);
    assert!(status.success(), "{status}\n{}", up.output());
}

#[test]
fn an_allowed_interpreter_runs_scripts_under_the_root_only() {
    let lab = Lab::new("interpreter", "drone7");
    let python = python();
    let mut agent = lab.agent(&["--allow-interpreter", python.to_str().unwrap()]);
    let code = lab.flow(
        "py-code",
        &format!(r#"[{}, -c, "open('pwned.txt', 'w')"]"#, python.display()),
    );
    lab.refused(
        &mut agent,
        &code,
        &format!(
            "operator 'pwn': agent 'drone7' runs interpreter '{}'",
            python.display()
        ),
    );
    assert!(
        agent.output().contains("'-c' comes before any script"),
        "{}",
        agent.output()
    );
    assert!(!lab.root.join("pwned.txt").exists(), "the -c code ran");
    write(
        &lab.root,
        "op.py",
        "import time\nfrom hitl_flow import Node\nopen('ran.txt', 'w').write('ran')\n\
         with Node.from_env() as node:\n    while node.running:\n        time.sleep(0.05)\n",
    );
    let script = lab.flow("py-script", &format!("[{}, op.py]", python.display()));
    let mut up = lab.up(&script);
    up.ready("pwn", WAIT);
    // `up` handles Ctrl-C once the flow has started; the remote operator can be ready first.
    flow_started(&mut up);
    assert!(lab.root.join("ran.txt").is_file());
    up.signal(libc::SIGINT);
    let status = up.wait_exit(WAIT);
    assert!(status.success(), "{status}\n{}", up.output());
}
