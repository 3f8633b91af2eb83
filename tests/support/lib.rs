//! Helpers for end-to-end tests: start the real `hitl-flow` binary on a private router port,
//! read its output line by line, and wait for events (a line, an exit) with timeouts — never sleeps.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "test helpers: a failure is a test failure"
)]

pub mod events;
pub mod logfile;
pub mod netns;
pub mod process;
pub mod watch;

use std::{
    path::{Path, PathBuf},
    process::{Command, ExitStatus},
    time::{Duration, Instant},
};

pub use process::Collected;

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The `hitl-flow` binary built beside this test (`cargo build -p hitl-flow` first; the test
/// script does), or the one `HITL_FLOW_BIN` names (a build with other features, kept apart from
/// the default build a shared target directory may replace meanwhile).
pub fn bin() -> PathBuf {
    if let Some(bin) = std::env::var_os("HITL_FLOW_BIN") {
        return PathBuf::from(bin);
    }
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().parent().unwrap();
    let bin = dir.join("hitl-flow");
    assert!(
        bin.is_file(),
        "{} not found: run `cargo build -p hitl-flow` first (scripts/test does)",
        bin.display()
    );
    bin
}

/// A TCP port nothing listens on right now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A fresh directory for one test's files.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hitl-e2e-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// A running `hitl-flow` command on its own router port, its output collected line by line
/// ([`Collected`]: `wait_for`, `wait_exit`, `output`, `seen`, `child` through `Deref`).
pub struct Running {
    pub port: u16,
    process: Collected,
}

impl Running {
    /// Starts `hitl-flow ARGS...` with its own router port.
    pub fn start(args: &[&str]) -> Self {
        Self::start_on(free_port(), args)
    }

    pub fn start_on(port: u16, args: &[&str]) -> Self {
        let mut command = Command::new(bin());
        command
            .args(args)
            .env("HITL_ROUTER_PORT", port.to_string())
            .env("NO_COLOR", "1");
        Running {
            port,
            process: Collected::spawn(&mut command, ""),
        }
    }

    /// The pid the launcher reported for `operator` ("started 'x' (pid N)").
    pub fn pid_of(&mut self, operator: &str, timeout: Duration) -> u32 {
        self.pid_after(&format!("started '{operator}'"), timeout)
    }
}

// A `Running` is a collected process with a port: every test reads its lines the same way.
impl std::ops::Deref for Running {
    type Target = Collected;

    fn deref(&self) -> &Collected {
        &self.process
    }
}

impl std::ops::DerefMut for Running {
    fn deref_mut(&mut self) -> &mut Collected {
        &mut self.process
    }
}

pub fn send_signal(pid: u32, signal: libc::c_int) {
    #[expect(unsafe_code, reason = "kill(2) has no memory-safety preconditions")]
    // SAFETY: see reason above.
    unsafe {
        libc::kill(libc::pid_t::try_from(pid).unwrap(), signal);
    }
}

/// Stops one thread of another process for `duration`, as a debugger's breakpoint does, while
/// the process's other threads (its Zenoh session among them) run on. `tid` is a thread id; a
/// process's main thread has its pid. Panics if the thread cannot be traced.
pub fn freeze_thread(tid: u32, duration: std::time::Duration) {
    let tid = libc::pid_t::try_from(tid).unwrap();
    #[expect(
        unsafe_code,
        reason = "ptrace(2) and waitpid(2) on a thread id, with no memory handed over but a status word"
    )]
    // SAFETY: see reason above; `status` outlives the call that writes it.
    unsafe {
        let null = std::ptr::null_mut::<libc::c_void>();
        assert_eq!(
            libc::ptrace(libc::PTRACE_SEIZE, tid, null, null),
            0,
            "seize {tid}"
        );
        assert_eq!(
            libc::ptrace(libc::PTRACE_INTERRUPT, tid, null, null),
            0,
            "interrupt {tid}"
        );
        let mut status = 0;
        assert_eq!(
            libc::waitpid(tid, &mut status, libc::__WALL),
            tid,
            "wait for {tid}"
        );
        assert!(
            libc::WIFSTOPPED(status),
            "thread {tid} did not stop: {status:#x}"
        );
        std::thread::sleep(duration);
        assert_eq!(
            libc::ptrace(libc::PTRACE_DETACH, tid, null, null),
            0,
            "detach {tid}"
        );
    }
}

/// True while a process with this pid exists (and is not a zombie).
pub fn is_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => !stat
            .rsplit(')')
            .next()
            .unwrap_or("")
            .trim_start()
            .starts_with('Z'),
        Err(_) => false,
    }
}

/// `hitl-flow agent --name NAME ARGS` on this machine: its operators' session on a free
/// loopback port, its logs in `log_dir`. Returned once it serves — its start line, since an
/// agent has no event stream.
pub fn start_agent(name: &str, args: &[&str], log_dir: &Path) -> Collected {
    let mut command = Command::new(bin());
    command
        .args(["agent", "--name", name])
        .args(args)
        .env("HITL_ROUTER_PORT", free_port().to_string())
        .env("HITL_LOG_DIR", log_dir)
        .env("NO_COLOR", "1");
    let mut agent = Collected::spawn(&mut command, &format!("{name} "));
    agent.wait_for(
        &format!("agent '{name}' (protocol "),
        Duration::from_secs(30),
    );
    agent
}

/// Processes whose parent is `pid` (a launcher's or an agent's operators).
pub fn children_of(pid: u32) -> Vec<u32> {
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

/// Waits until none of `pids` is alive; panics naming the survivors on timeout.
pub fn wait_all_gone(pids: &[u32], timeout: Duration) {
    let deadline = Instant::now() + timeout;
    while pids.iter().any(|p| is_alive(*p)) {
        assert!(
            Instant::now() < deadline,
            "still alive after {timeout:?}: {:?}",
            pids.iter().filter(|p| is_alive(**p)).collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The project's Python (the venv `scripts/setup` makes), or a clear failure.
pub fn python() -> PathBuf {
    if let Some(python) = std::env::var_os("HITL_PYTHON") {
        return PathBuf::from(python);
    }
    let python = repo().join(".venv/bin/python");
    assert!(
        python.is_file(),
        "{} not found: run `scripts/setup` (it creates the Python environment)",
        python.display()
    );
    python
}

/// Runs `hitl-flow up FILE --until OPERATOR` to the end (at most 60 s of flow) and returns its
/// exit status and whole output.
pub fn run_until(file: &Path, operator: &str) -> (ExitStatus, String) {
    let mut up = Running::start(&[
        "up",
        file.to_str().unwrap(),
        "--until",
        operator,
        "--timeout",
        "60",
    ]);
    let status = up.wait_exit(Duration::from_secs(90));
    (status, up.output())
}

/// The world file the repository ships.
pub fn world() -> PathBuf {
    repo().join("configs/worlds/goto-tag.yaml")
}

/// A flow in which the scripted human flies demonstrations of the simulated vehicle through the
/// arbiter: sim, apriltag, expert, task and arbiter. `sim_params` are extra entries for the sim's
/// params (`spawn_set: eval, seed: 3`), `more` is YAML for further operators, indented as
/// operators.
pub fn expert_flight(name: &str, sim_params: &str, more: &str) -> String {
    format!(
        r#"
name: {name}
operators:
  sim:
    op: sim
    inputs: {{ command: arbiter/command, episode: arbiter/episode }}
    params: {{ world: {world}, command_timeout_s: 0.1, land_timeout_s: 3.0, {sim_params} }}
  apriltag:
    op: apriltag
    inputs: {{ image: sim/image }}
  expert:
    op: expert
    inputs: {{ pose: sim/pose, target: sim/target, episode: arbiter/episode }}
  task:
    op: task
    inputs: {{ episode: arbiter/episode, features: apriltag/features, state: sim/state }}
  arbiter:
    op: arbiter
    critical: true
    inputs: {{ human: expert/human, vehicle: sim/state, task: task/status }}
    params: {{ episode_kind: demonstration, auto_start_s: 0.5 }}
{more}"#,
        world = world().display()
    )
}

/// The embedded default's shape: the shipped policy flies rollouts through the arbiter while
/// the expert supervises. `expert_params` and `arbiter_params` are extra params entries
/// (`supervise: false`), `sim_params` as for [`expert_flight`]. The human, the policy and the
/// arbiter come back only 5 s (the longest backoff) after a failure, so a test that kills one
/// sees the flow go on without it (an operator that fails for good would stop the whole flow);
/// the vehicle's watchdog lands it 1.5 s after its last command, well before that.
pub fn rollout_flight(
    name: &str,
    sim_params: &str,
    expert_params: &str,
    arbiter_params: &str,
) -> String {
    format!(
        r#"
name: {name}
operators:
  sim:
    op: sim
    inputs: {{ command: arbiter/command, episode: arbiter/episode }}
    params: {{ world: {world}, command_timeout_s: 0.1, land_timeout_s: 1.5, {sim_params} }}
  apriltag:
    op: apriltag
    inputs: {{ image: sim/image }}
  policy:
    op: policy
    inputs: {{ features: apriltag/features }}
    params: {{ model: {model} }}
    restart: {restart}
  expert:
    op: expert
    inputs: {{ pose: sim/pose, target: sim/target, obstacle: sim/obstacle, episode: arbiter/episode }}
    params: {{ seed: 1, {expert_params} }}
    restart: {restart}
  task:
    op: task
    inputs: {{ episode: arbiter/episode, features: apriltag/features, state: sim/state }}
  arbiter:
    op: arbiter
    inputs: {{ human: expert/human, policy: policy/action, vehicle: sim/state, task: task/status }}
    params: {{ episode_kind: rollout, auto_start_s: 0.5, {arbiter_params} }}
    restart: {restart}
"#,
        restart = "{ policy: on-failure, max_restarts: 1, backoff_ms: 5000 }",
        world = world().display(),
        model = repo().join("policies/goto-tag.onnx").display()
    )
}

/// A flow of the simulated camera, the detector and a policy operator with `policy` YAML lines
/// (params, env, restart) under it; `sim_inputs` wires the sim (`{ command: policy/command }`
/// or `{}`).
pub fn policy_flight(name: &str, sim_inputs: &str, sim_params: &str, policy: &str) -> String {
    format!(
        r#"
name: {name}
operators:
  sim:
    op: sim
    inputs: {sim_inputs}
    params: {{ world: {world}, {sim_params} }}
  apriltag:
    op: apriltag
    inputs: {{ image: sim/image }}
  policy:
    op: policy
    inputs: {{ features: apriltag/features }}
{policy}
"#,
        world = world().display()
    )
}

/// A Zenoh client of the flow's router on `port`, for tests that watch data keys themselves.
pub fn client(port: u16) -> zenoh::Session {
    use zenoh::Wait;
    let config = zenoh::Config::from_json5(&format!(
        r#"{{ mode: "client", connect: {{ endpoints: ["tcp/127.0.0.1:{port}"] }}, scouting: {{ multicast: {{ enabled: false }} }} }}"#
    ))
    .unwrap();
    zenoh::open(config).wait().unwrap()
}

/// `hitl-flow up` of the embedded default (dataflows/sim-goto-tag.yaml) for `episodes`
/// episodes, stopped after `timeout_s` at the latest.
pub fn fly_the_default(episodes: u64, timeout_s: u64) -> Running {
    let flow = repo().join("dataflows/sim-goto-tag.yaml");
    Running::start(&[
        "up",
        &flow.to_string_lossy(),
        "--episodes",
        &episodes.to_string(),
        "--timeout",
        &timeout_s.to_string(),
    ])
}

/// The test models (tests/fixtures/models/make_models.py), written into `dir/models`.
pub fn fixture_models(dir: &Path) -> PathBuf {
    let models = dir.join("models");
    let status = Command::new(python())
        .arg(repo().join("tests/fixtures/models/make_models.py"))
        .arg(&models)
        .status()
        .unwrap();
    assert!(status.success(), "make_models.py failed");
    models
}

/// A finished command's stdout then stderr, as text (for assertions and failure messages).
/// `up --episodes N`'s closing line — "… stopped cleanly (10 episodes: 9 success (90 %), 1
/// timeout)" — and its episode and success counts.
pub fn episode_summary(output: &str) -> (String, u64, u64) {
    let line = output
        .lines()
        .find(|l| l.contains("stopped cleanly (") && l.contains(" episodes: "))
        .unwrap_or_else(|| panic!("no episode summary:\n{output}"));
    let after = line.split("stopped cleanly (").nth(1).unwrap_or_default();
    let number = |text: &str| -> u64 {
        text.split(' ')
            .next()
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no count in the episode summary: {line}"))
    };
    let total = number(after);
    let successes = number(after.split("episodes: ").nth(1).unwrap_or_default());
    (line.to_owned(), total, successes)
}

pub fn output_text(output: &std::process::Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// Waits until an episode file exists and has still been growing 3 s after it appeared (the
/// recorder flushed it about three times); its name.
pub fn wait_for_growth(run: &Path, timeout: Duration) -> String {
    let deadline = Instant::now() + timeout;
    let mut seen: Option<(String, Instant, u64)> = None;
    loop {
        assert!(Instant::now() < deadline, "no episode file grew in {run:?}");
        std::thread::sleep(Duration::from_millis(50)); // polling a file, not timing the flow
        match &mut seen {
            None => {
                let name = std::fs::read_dir(run)
                    .unwrap()
                    .filter_map(|e| e.ok()?.file_name().into_string().ok())
                    .find(|n| n.starts_with("episode-"));
                seen = name.map(|n| (n, Instant::now(), 0));
            }
            Some((name, since, size)) => {
                let now = std::fs::metadata(run.join(&*name)).map_or(0, |m| m.len());
                if now > *size {
                    *size = now;
                    if since.elapsed() > Duration::from_secs(3) {
                        return name.clone();
                    }
                }
            }
        }
    }
}

/// A flow named `name` in which 400 ticks pass through the Python example operator
/// (examples/python/doubler.py, factor 1 so counts stay contiguous) to a sink that checks every
/// one arrived, in order: it prints [`DOUBLED_ALL`] when they did.
pub fn python_doubler_flow(name: &str) -> String {
    format!(
        "\
name: {name}
operators:
  ticker: {{ op: ticker, params: {{ rate_hz: 200, count: 400 }} }}
  doubler:
    run: [{python}, {script}]
    inputs: {{ tick: ticker/tick }}
    outputs: {{ tick: Tick }}
    params: {{ factor: 1 }}
  sink: {{ op: sink, inputs: {{ tick: doubler/tick }}, params: {{ expect: 400 }} }}
",
        python = python().display(),
        script = repo().join("examples/python/doubler.py").display()
    )
}

/// What the sink of [`python_doubler_flow`] prints when every tick arrived.
pub const DOUBLED_ALL: &str = "done: received 400 ticks in order, 0 gaps, 0 undecodable";
