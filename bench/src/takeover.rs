//! `hitl-bench override`: a human input published → the vehicle command that answers it
//! received by the vehicle's side, through the arbiter, on an idle flow and with the camera,
//! detector and policy at full rate; anchored on raw Zenoh's one hop in the same run.
//!
//! The benchmark's probe (a `run:` operator of a generated flow, `control_path: true` as a
//! teleop is) plays the human and the vehicle: it publishes `VehicleState` at 20 Hz on its own key (never the sim's), the arbiter's
//! `vehicle` input, and `HumanInput` on the arbiter's `human` input. Once the arbiter flies a
//! rollout with the policy in control, the inputs alternate: *release* (deadman up, forward
//! stick at a value no other input had: the human takes over, the command's forward velocity is
//! that stick × the vehicle's limit) and *hold* (deadman down, sticks centred: the policy gets
//! control back). Each is answered by the first command that says so — source human with that
//! velocity, or source policy — not by any command: the 50 Hz timer's commands still carry the
//! previous decision. Time: the probe's `now_ns()` just before publishing the input → its
//! `now_ns()` when its event loop hands it the command (the command's own stamp splits the two
//! legs). 15–45 ms pass between inputs, so they are not in step with the arbiter's timer.
//!
//! Idle flow: the probe is also the policy (a fixed action at 30 Hz). Under load: the shipped
//! flow's sim, apriltag and policy operators run with it (30 Hz rendering, the real detector,
//! ONNX Runtime on every frame; the sim is commanded by the arbiter), and raw Zenoh's hop is
//! measured a second time while that load still runs. Last, the same load with the sim as the
//! vehicle: the arbiter follows the sim's state, and the time ends when the sim acted on the
//! command (`VehicleState.command_handled_ns` of the state that names the command's stamp; the
//! sim publishes its state at once when the source of control changes).

use std::{
    path::PathBuf,
    process::ExitCode,
    time::{Duration, Instant},
};

use hitl_schemas::{
    ControlSource, ControlTick, EpisodeEvent, EpisodeEventKind, Features, FlightMode, Header,
    HumanInput, PolicyAction, VehicleCommand, VehicleState,
};
use hitl_sdk::{now_ns, Events, InputMode, Node, Output};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::{
    flows::{self, Scratch, Up},
    hop::{self, Api, Measure},
    stats::{mark, us, Summary},
    wake::Jitter,
};

const PROBE: &str = "probe";
/// The vehicle's forward limit the generated arbiter is given (m/s at full stick).
const MAX_VX_M_S: f64 = 1.5;
/// A command that has not come within this long after its input is a miss.
const ANSWER_TIMEOUT: Duration = Duration::from_millis(100);
/// The budget (docs/benchmarks.md): p99 under load below this, and within `RATIO` of raw p99.
const BUDGET_P99_US: f64 = 2000.0;
const BUDGET_RATIO: f64 = 2.5;

/// Human input → vehicle command latency through the arbiter, idle and under load.
///
/// Runs generated flows (`hitl-flow up`) of the arbiter and a probe that plays the human and
/// the vehicle; under load, with the sim, apriltag and policy operators of --flow. The anchor is
/// raw Zenoh's one hop between two processes, measured in the same run.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Human inputs measured per flow.
    #[arg(long, default_value_t = 1000)]
    samples: usize,
    /// Samples of the raw Zenoh anchor (one every 5 ms).
    #[arg(long, default_value_t = 2000)]
    anchor_samples: u64,
    /// The flow whose sim, apriltag and policy operators make the load.
    #[arg(long, default_value = "dataflows/sim-goto-tag.yaml")]
    flow: PathBuf,
    /// Router port for the benchmark's processes and flows.
    #[arg(long, default_value_t = 7461)]
    port: u16,
    /// Keep the generated flows, reports and logs.
    #[arg(long)]
    keep: bool,
    /// Experiment: once the flows start, give the control path (the arbiter and the probe, all
    /// their threads) real-time priority N (`chrt -a -f -p N`; needs CAP_SYS_NICE), to see what
    /// scheduling buys under load.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=99))]
    control_priority: Option<u8>,
}

/// The probe (hidden `hitl-bench override-probe`), run by `up` as an operator of the flow.
#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    #[arg(long)]
    samples: usize,
    #[arg(long)]
    report: PathBuf,
    /// Publish a fixed policy action at 30 Hz on output `action` (the idle flow has no policy).
    #[arg(long)]
    fake_policy: bool,
    /// After reporting, keep flying until REPORT.done exists, at most this many seconds.
    #[arg(long, default_value_t = 0.0)]
    linger_s: f64,
    /// The sim is the vehicle (input `vehicle_state`): time each input to the sim acting on
    /// its command, and publish no state of the probe's own.
    #[arg(long)]
    sim_vehicle: bool,
}

/// What the probe writes.
#[derive(Debug, Default, Serialize, Deserialize)]
struct ProbeReport {
    /// Input published → command in the probe's code.
    total_us: Vec<f64>,
    /// Input published → command published (the arbiter's stamp).
    up_us: Vec<f64>,
    /// Command published → command in the probe's code.
    down_us: Vec<f64>,
    /// Inputs no command answered within `ANSWER_TIMEOUT`.
    misses: u64,
    seconds: f64,
    /// Seen on the way (under load): feature vectors, those with the tag in view, and policy
    /// actions that ran the model.
    features: u64,
    valid_features: u64,
    inferences: u64,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-flow -p hitl-bench` and run `target/release/hitl-bench override`.");
    }
    anyhow::ensure!(args.samples > 0, "--samples must be positive");
    crate::exe::hitl_flow()?;
    let shipped = flows::load(&args.flow)?;
    let mut scratch = Scratch::new("override")?;
    if args.keep {
        scratch.keep();
    }
    let _router = hitl_launch::up::host_router(args.port)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .ok_or_else(|| anyhow::anyhow!("port {} is taken; pass --port", args.port))?;
    let anchor_args = hop::Args {
        samples: args.anchor_samples,
        sizes: vec![64],
        throughput_seconds: 3.0,
        rounds: 1,
        port: args.port,
    };
    let measured = (|| {
        eprintln!("raw Zenoh one hop, idle…");
        let raw = hop::measure(&anchor_args, Api::Raw, Measure::Latency, 64)?;
        eprintln!("override, idle flow…");
        let idle = run_flow(&args, &scratch, None, || Ok(()))?;
        eprintln!("override, under load…");
        let mut raw_loaded = None;
        let loaded = run_flow(&args, &scratch, Some((&shipped, Vehicle::Probe)), || {
            eprintln!("raw Zenoh one hop, under the same load…");
            raw_loaded = Some(hop::measure(&anchor_args, Api::Raw, Measure::Latency, 64)?);
            Ok(())
        })?;
        eprintln!("override, under load, the sim as the vehicle…");
        let sim = run_flow(&args, &scratch, Some((&shipped, Vehicle::Sim)), || Ok(()))?;
        anyhow::Ok((raw, idle, loaded, raw_loaded, sim))
    })();
    let (raw, idle, loaded, raw_loaded, sim) = match measured {
        Ok(m) => m,
        Err(e) => {
            scratch.keep();
            return Err(e);
        }
    };

    let a = Summary::of(&idle.total_us);
    let b = Summary::of(&loaded.total_us);
    let c = Summary::of(&sim.total_us);
    println!("| measurement | p50 (µs) | p99 (µs) | max (µs) | p99 / raw p99 | budget |");
    println!("|---|---|---|---|---|---|");
    println!(
        "| raw Zenoh one hop, two processes (anchor) | {:.1} | {:.1} | — | 1.00 | |",
        raw.p50_us, raw.p99_us
    );
    println!(
        "| (a) override, idle flow | {:.1} | {:.1} | {:.1} | {:.2} | |",
        a.p50,
        a.p99,
        a.max,
        a.p99 / raw.p99_us
    );
    let met = b.p99 < BUDGET_P99_US && b.p99 <= BUDGET_RATIO * raw.p99_us;
    println!(
        "| (b) override, camera + detector + policy at full rate | {:.1} | {:.1} | {:.1} | {:.2} | p99 < {BUDGET_P99_US:.0} µs and ≤ {BUDGET_RATIO} × raw {} |",
        b.p50,
        b.p99,
        b.max,
        b.p99 / raw.p99_us,
        mark(met)
    );
    let met = c.p99 < BUDGET_P99_US && c.p99 <= BUDGET_RATIO * raw.p99_us;
    println!(
        "| (c) as (b), the sim is the vehicle: input → the sim acted on the command | {:.1} | {:.1} | {:.1} | {:.2} | p99 < {BUDGET_P99_US:.0} µs and ≤ {BUDGET_RATIO} × raw {} |",
        c.p50,
        c.p99,
        c.max,
        c.p99 / raw.p99_us,
        mark(met)
    );
    if let Some(r) = &raw_loaded {
        println!(
            "| raw Zenoh one hop, under the load of (b) | {:.1} | {:.1} | — | {:.2} | |",
            r.p50_us,
            r.p99_us,
            r.p99_us / raw.p99_us
        );
    }
    println!();
    println!("| flow | inputs | missed | input → command sent p50 / p99 (µs) | command sent → vehicle p50 / p99 (µs) | frames/s | with tag | inferences/s |");
    println!("|---|---|---|---|---|---|---|---|");
    for (name, r) in [
        ("(a) idle", &idle),
        ("(b) load", &loaded),
        ("(c) sim", &sim),
    ] {
        let (up, down) = (Summary::of(&r.up_us), Summary::of(&r.down_us));
        let per_s = |n: u64| n as f64 / r.seconds.max(1e-9);
        println!(
            "| {name} | {} | {} | {:.1} / {:.1} | {:.1} / {:.1} | {:.1} | {:.0} % | {:.1} |",
            r.total_us.len(),
            r.misses,
            up.p50,
            up.p99,
            down.p50,
            down.p99,
            per_s(r.features),
            100.0 * r.valid_features as f64 / r.features.max(1) as f64,
            per_s(r.inferences),
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Who plays the vehicle under load: the arbiter follows its state, and its receipt ends the
/// time.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Vehicle {
    Probe,
    Sim,
}

/// Runs one generated flow until the probe reports; `meanwhile` runs after the report, while
/// the flow still runs (the probe lingers until it returns).
fn run_flow(
    args: &Args,
    scratch: &Scratch,
    load: Option<(&hitl_launch::spec::Dataflow, Vehicle)>,
    meanwhile: impl FnOnce() -> anyhow::Result<()>,
) -> anyhow::Result<ProbeReport> {
    let name = match load {
        None => "idle",
        Some((_, Vehicle::Probe)) => "loaded",
        Some((_, Vehicle::Sim)) => "sim",
    };
    let report = scratch.path(&format!("{name}.json"));
    let done = report.with_extension("done");
    let exe = crate::exe::bench()?.display().to_string();
    let mut probe_run = vec![
        exe,
        "override-probe".into(),
        "--samples".into(),
        args.samples.to_string(),
        "--report".into(),
        report.display().to_string(),
    ];
    let mut operators = serde_json::Map::new();
    let every = Some(InputMode::Every);
    let mut probe_inputs = json!({
        "command": flows::input("arbiter/command", every, Some(1024)),
        "tick": flows::input("arbiter/tick", Some(InputMode::Latest), None),
        "episode": flows::input("arbiter/episode", every, None),
    });
    let mut probe_outputs = json!({ "human": "HumanInput", "state": "VehicleState" });
    let mut vehicle_state = format!("{PROBE}/state");
    let policy_action = match load {
        None => {
            probe_run.push("--fake-policy".into());
            probe_outputs["action"] = json!("PolicyAction");
            format!("{PROBE}/action")
        }
        Some((shipped, vehicle)) => {
            probe_run.extend(["--linger-s".into(), "120".into()]);
            let base = shipped.base_dir();
            let sim = flows::of_kind(shipped, "sim")?;
            let tags = flows::of_kind(shipped, "apriltag")?;
            let policy = flows::of_kind(shipped, "policy")?;
            let ids = [sim.id.clone(), tags.id.clone(), policy.id.clone()];
            for op in [sim, tags, policy] {
                // Inputs from what the generated flow has (the sim's command and episode come
                // from its arbiter, whose vehicle input is the probe's, never the sim's state).
                let keep = |i: &hitl_launch::spec::InputSpec| {
                    ids.contains(&i.from_operator) || i.from_operator == "arbiter"
                };
                operators.insert(op.id.clone(), flows::operator(op, &base, keep));
            }
            probe_inputs["features"] = flows::input(&format!("{}/features", tags.id), every, None);
            probe_inputs["policy_action"] =
                flows::input(&format!("{}/action", policy.id), every, None);
            if vehicle == Vehicle::Sim {
                probe_run.push("--sim-vehicle".into());
                vehicle_state = format!("{}/state", ids[0]);
                probe_inputs["vehicle_state"] = flows::input(&vehicle_state, every, Some(1024));
            }
            format!("{}/action", policy.id)
        }
    };
    // The probe stands in for the teleop (and, but for (c), the vehicle driver): on the
    // control path, as `up` runs those.
    operators.insert(
        PROBE.into(),
        json!({
            "run": probe_run,
            "inputs": probe_inputs,
            "outputs": probe_outputs,
            "control_path": true,
        }),
    );
    operators.insert(
        "arbiter".into(),
        json!({
            "op": "arbiter",
            "critical": true,
            "inputs": {
                "human": format!("{PROBE}/human"),
                "vehicle": vehicle_state,
                "policy": policy_action,
            },
            "params": {
                "episode_kind": "rollout",
                "auto_start_s": 0.5,
                "max_velocity_m_s": [MAX_VX_M_S, 1.5, 1.0],
            },
        }),
    );
    let file = scratch.path(&format!("override-{name}.yaml"));
    flows::write(
        &file,
        &json!({ "name": format!("bench-override-{name}"), "operators": operators }),
    )?;
    // Far more than the run needs: 1000 inputs take ~35 s.
    let budget = Duration::from_secs(60)
        + Duration::from_millis(100) * u32::try_from(args.samples).unwrap_or(u32::MAX);
    let mut up = Up::start(&file, args.port, PROBE, budget + Duration::from_secs(180))?;
    if let Some(priority) = args.control_priority {
        let vehicle = match load {
            Some((shipped, Vehicle::Sim)) => flows::of_kind(shipped, "sim")?.id.clone(),
            _ => PROBE.to_owned(),
        };
        for operator in ["arbiter", PROBE, vehicle.as_str()] {
            let pid = up.pid_of(operator, Duration::from_secs(10))?;
            flows::real_time(pid, priority)?;
        }
    }
    let result: ProbeReport = flows::wait_report(&mut up, &report, budget)?;
    let meanwhile = meanwhile();
    std::fs::write(&done, b"")?;
    up.wait(Duration::from_secs(60))?;
    meanwhile?;
    Ok(result)
}

/// Everything the probe's loop waits for, in priority order.
enum Ev {
    Command(VehicleCommand),
    Vehicle(VehicleState),
    Tick(ControlTick),
    Episode(EpisodeEvent),
    Features(Features),
    Action(PolicyAction),
    State,
    Policy,
}

/// What answers an input.
#[derive(Debug, Clone, Copy)]
enum Expect {
    /// The human flies, forward at this velocity.
    Human { vx_m_s: f64 },
    /// The policy flies.
    Policy,
}

impl Expect {
    fn answered_by(self, command: &VehicleCommand) -> bool {
        match self {
            Expect::Human { vx_m_s } => {
                command.source == ControlSource::Human
                    && (command.velocity.vx_m_s - vx_m_s).abs() < 1e-9
            }
            Expect::Policy => command.source == ControlSource::Policy,
        }
    }
}

struct Probe {
    human: Output<HumanInput>,
    state: Output<VehicleState>,
    action: Option<Output<PolicyAction>>,
    /// The sim plays the vehicle: its states say when it acted on which command.
    sim_vehicle: bool,
    /// The latest states' (command stamp, when the sim acted on it), newest last.
    acted: std::collections::VecDeque<(u64, u64)>,
    /// The arbiter's state in its latest tick.
    arbiter_state: String,
    episode_id: u64,
    counting: bool,
    report: ProbeReport,
}

pub fn probe(args: ProbeArgs) -> anyhow::Result<ExitCode> {
    let node = Node::from_env()?;
    let mut events = node.events::<Ev>();
    // The command first: it is what is timed.
    events.input("command", Ev::Command)?;
    if node.has_input("vehicle_state") {
        events.input("vehicle_state", Ev::Vehicle)?;
    }
    events.input("tick", Ev::Tick)?;
    events.input("episode", Ev::Episode)?;
    if node.has_input("features") {
        events.input("features", Ev::Features)?;
    }
    if node.has_input("policy_action") {
        events.input("policy_action", Ev::Action)?;
    }
    if !args.sim_vehicle {
        events.timer(Duration::from_millis(50), || Ev::State)?;
    }
    if args.fake_policy {
        events.timer(Duration::from_micros(33_333), || Ev::Policy)?;
    }
    let mut probe = Probe {
        human: node.output("human")?,
        state: node.output("state")?,
        action: if args.fake_policy {
            Some(node.output("action")?)
        } else {
            None
        },
        sim_vehicle: args.sim_vehicle,
        acted: std::collections::VecDeque::new(),
        arbiter_state: String::new(),
        episode_id: 0,
        counting: false,
        report: ProbeReport::default(),
    };
    probe.sync(&mut events)?;
    probe.measure(&mut events, args.samples)?;
    flows::write_report(&args.report, &probe.report)?;
    if args.linger_s > 0.0 {
        let done = args.report.with_extension("done");
        let until = Instant::now() + Duration::try_from_secs_f64(args.linger_s)?;
        let mut next = Instant::now();
        while !done.exists() && Instant::now() < until && events.is_running() {
            if Instant::now() >= next {
                probe.send_human(true, 0.0)?;
                next += Duration::from_millis(20);
            }
            probe.serve_for(&mut events, Duration::from_millis(20))?;
        }
    }
    Ok(ExitCode::SUCCESS)
}

impl Probe {
    /// Publishes a human input (deadman, forward stick); returns its stamp.
    fn send_human(&mut self, deadman: bool, forward: f32) -> anyhow::Result<u64> {
        let stamp_ns = now_ns();
        self.human.send(HumanInput {
            header: Header {
                seq: 0,
                stamp_ns,
                ..Default::default()
            },
            axes: vec![forward, 0.0, 0.0, 0.0],
            buttons: vec![false, false],
            deadman,
            estop: false,
            chain: Default::default(),
        })?;
        Ok(stamp_ns)
    }

    /// Handles one event; a command is handed back.
    fn handle(&mut self, event: Ev) -> anyhow::Result<Option<VehicleCommand>> {
        match event {
            Ev::Command(command) => return Ok(Some(command)),
            Ev::Vehicle(state) => {
                if self.acted.len() == 64 {
                    self.acted.pop_front();
                }
                self.acted
                    .push_back((state.command_stamp_ns, state.command_handled_ns));
            }
            Ev::Tick(tick) => self.arbiter_state = tick.state,
            Ev::Episode(e) => {
                if e.kind == EpisodeEventKind::Started {
                    self.episode_id = e.episode_id;
                }
            }
            Ev::Features(f) => {
                if self.counting {
                    self.report.features += 1;
                    self.report.valid_features += u64::from(f.valid);
                }
            }
            Ev::Action(a) => {
                if self.counting {
                    self.report.inferences += u64::from(a.inference_us > 0);
                }
            }
            Ev::State => {
                self.state.send(VehicleState {
                    header: Header::default(),
                    mode: FlightMode::Velocity,
                    battery_fraction: 1.0,
                    last_command_source: ControlSource::Policy,
                    episode_id: self.episode_id,
                    ..VehicleState::default()
                })?;
            }
            Ev::Policy => {
                if let Some(action) = self.action.as_mut() {
                    action.send(PolicyAction {
                        action: vec![0.2, 0.0, 0.0],
                        model_id: "bench".into(),
                        ..PolicyAction::default()
                    })?;
                }
            }
        }
        Ok(None)
    }

    /// Serves events for `duration`.
    fn serve_for(&mut self, events: &mut Events<Ev>, duration: Duration) -> anyhow::Result<()> {
        let until = Instant::now() + duration;
        loop {
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(());
            }
            match events.next_timeout(left) {
                Some(event) => {
                    self.handle(event.value)?;
                }
                None if !events.is_running() => anyhow::bail!("stopped"),
                None => {}
            }
        }
    }

    /// Holds the deadman with centred sticks (taking over first if the arbiter is in
    /// failsafe) until the arbiter says the policy flies.
    fn sync(&mut self, events: &mut Events<Ev>) -> anyhow::Result<()> {
        let deadline = Instant::now() + Duration::from_secs(60);
        self.arbiter_state.clear();
        while self.arbiter_state != "autonomous" {
            anyhow::ensure!(
                Instant::now() < deadline,
                "the arbiter did not let the policy fly within 60 s (last state '{}')",
                self.arbiter_state
            );
            if self.arbiter_state == "failsafe" {
                self.send_human(false, 0.5)?;
            } else {
                self.send_human(true, 0.0)?;
            }
            self.serve_for(events, Duration::from_millis(20))?;
        }
        Ok(())
    }

    fn measure(&mut self, events: &mut Events<Ev>, samples: usize) -> anyhow::Result<()> {
        let mut jitter = Jitter(0x2545_f491_4f6c_dd1d);
        let started = Instant::now();
        self.counting = true;
        let mut release = true;
        let mut sent = 0usize;
        while self.report.total_us.len() < samples {
            sent += 1;
            let forward = 0.01 + 0.001 * (sent % 100) as f32;
            let expect = if release {
                Expect::Human {
                    vx_m_s: f64::from(forward) * MAX_VX_M_S,
                }
            } else {
                Expect::Policy
            };
            let sent_ns = if release {
                self.send_human(false, forward)?
            } else {
                self.send_human(true, 0.0)?
            };
            match self.answer(events, expect)? {
                Some((received_ns, command_ns)) => {
                    self.report.total_us.push(us(received_ns, sent_ns));
                    self.report.up_us.push(us(command_ns, sent_ns));
                    self.report.down_us.push(us(received_ns, command_ns));
                    release = !release;
                }
                None => {
                    self.report.misses += 1;
                    anyhow::ensure!(
                        self.report.misses <= 20 + samples as u64 / 10,
                        "{} inputs went unanswered (arbiter in '{}')",
                        self.report.misses,
                        self.arbiter_state
                    );
                    self.sync(events)?;
                    release = true;
                }
            }
            self.serve_for(events, Duration::from_millis(15 + jitter.below(30)))?;
        }
        self.counting = false;
        self.report.seconds = started.elapsed().as_secs_f64();
        Ok(())
    }

    /// The first command `expect` accepts: when the probe had it, and its stamp.
    fn answer(
        &mut self,
        events: &mut Events<Ev>,
        expect: Expect,
    ) -> anyhow::Result<Option<(u64, u64)>> {
        let until = Instant::now() + ANSWER_TIMEOUT;
        loop {
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            let Some(event) = events.next_timeout(left) else {
                anyhow::ensure!(events.is_running(), "stopped");
                continue;
            };
            if let Some(command) = self.handle(event.value)? {
                if expect.answered_by(&command) {
                    let received_ns = now_ns();
                    let stamp = command.header.stamp_ns;
                    if !self.sim_vehicle {
                        return Ok(Some((received_ns, stamp)));
                    }
                    return self.acted_on(events, stamp, until);
                }
            }
        }
    }

    /// When the sim acted on the command stamped `stamp`, from the state that says so (it may
    /// have come before the command itself reached the probe).
    fn acted_on(
        &mut self,
        events: &mut Events<Ev>,
        stamp: u64,
        until: Instant,
    ) -> anyhow::Result<Option<(u64, u64)>> {
        loop {
            if let Some(&(_, handled_ns)) = self.acted.iter().find(|(s, _)| *s == stamp) {
                return Ok(Some((handled_ns, stamp)));
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            match events.next_timeout(left) {
                Some(event) => {
                    self.handle(event.value)?;
                }
                None => anyhow::ensure!(events.is_running(), "stopped"),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use hitl_schemas::Velocity;

    use super::*;

    fn command(source: ControlSource, vx_m_s: f64) -> VehicleCommand {
        VehicleCommand {
            source,
            velocity: Velocity {
                vx_m_s,
                ..Velocity::default()
            },
            ..VehicleCommand::default()
        }
    }

    #[test]
    fn only_the_new_decision_answers() {
        let forward = 0.013f32;
        let human = Expect::Human {
            vx_m_s: f64::from(forward) * MAX_VX_M_S,
        };
        // The arbiter computes f64::from(axis) * limit: the same number.
        assert!(human.answered_by(&command(
            ControlSource::Human,
            f64::from(forward) * MAX_VX_M_S
        )));
        assert!(!human.answered_by(&command(ControlSource::Human, 0.012 * MAX_VX_M_S)));
        assert!(!human.answered_by(&command(ControlSource::Policy, 0.3)));
        assert!(Expect::Policy.answered_by(&command(ControlSource::Policy, 0.3)));
        assert!(!Expect::Policy.answered_by(&command(ControlSource::Human, 0.0)));
    }
}
