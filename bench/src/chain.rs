//! `hitl-bench chain`: where a camera frame's time goes on its way to a vehicle command,
//! per stage, from the `Trace` each stage stamps (schemas `Trace`), in the running sim flow.
//!
//! The shipped flow runs as it is (`hitl-flow up` of a copy with its file params made
//! absolute) with one more operator, the probe, on the arbiter's `tick` and `command` outputs.
//! After the policy first drives and a warm-up, the probe keeps every `ControlTick` whose source
//! is the policy and whose trace is complete, and every command the policy's decisions became.
//!
//! A tick is the arbiter's 50 Hz timer; its trace is that of the latest action, and its
//! `command_ns` is when the *timer's* command went out — 0 to 20 ms after the action. But the
//! arbiter commands at once on each action while the policy flies, so the arbiter stage is
//! measured to that command: the first policy command stamped after the action's receipt with
//! exactly the velocity the tick says the action became (`policy_command`). The timer's wait is
//! reported apart. Each action counts once, however many ticks repeat it.

use std::{
    path::PathBuf,
    process::ExitCode,
    time::{Duration, Instant},
};

use hitl_schemas::{ControlSource, ControlTick, Trace, VehicleCommand, Velocity};
use hitl_sdk::{InputMode, Node};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::{
    flows::{self, Scratch, Up},
    stats::{mark, ms, Summary},
};

const PROBE: &str = "chain_probe";
/// The budget (docs/benchmarks.md): everything but rendering, detection and inference, p50.
const BUDGET_BEYOND_COMPUTE_MS: f64 = 3.0;
/// A command later than this after the action's receipt is not the one made from it.
const MATCH_WITHIN_NS: u64 = 100_000_000;

/// Camera → vehicle command, per stage, in the running sim flow.
///
/// Runs --flow (the sim, the detector, the policy, the expert and the arbiter) for --seconds
/// and reports p50/p90/max of each stage of every policy action that became a command: render,
/// the image's hop, detection, the features' hop, inference, the action's hop, the arbiter.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Seconds measured.
    #[arg(long, default_value_t = 30.0)]
    seconds: f64,
    /// Seconds after the policy first drives before measuring.
    #[arg(long, default_value_t = 3.0)]
    warmup_s: f64,
    /// The flow to run.
    #[arg(long, default_value = "dataflows/sim-goto-tag.yaml")]
    flow: PathBuf,
    /// Router port for the flow.
    #[arg(long, default_value_t = 7462)]
    port: u16,
    /// Keep the generated flow, the report and the log.
    #[arg(long)]
    keep: bool,
}

/// The probe (hidden `hitl-bench chain-probe`), run by `up` as an operator of the flow.
#[derive(Debug, clap::Args)]
pub struct ProbeArgs {
    #[arg(long)]
    seconds: f64,
    #[arg(long)]
    warmup_s: f64,
    #[arg(long)]
    report: PathBuf,
}

#[derive(Debug, Default, Serialize, Deserialize)]
struct ProbeReport {
    /// Policy ticks with a complete trace, in arrival order.
    ticks: Vec<TickRecord>,
    /// Commands whose source is the policy, in arrival order.
    commands: Vec<CommandRecord>,
    /// Every tick seen while measuring, and those whose source was the policy.
    ticks_seen: u64,
    policy_ticks: u64,
    seconds: f64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct TickRecord {
    trace: Trace,
    policy_command: Velocity,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct CommandRecord {
    stamp_ns: u64,
    velocity: Velocity,
}

/// One action's way, in ms per stage.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stages {
    render: f64,
    image_hop: f64,
    detect: f64,
    features_hop: f64,
    infer: f64,
    action_hop: f64,
    /// To the command made from the action (`None`: not found).
    arbiter: Option<f64>,
    /// To the next timer tick's command.
    tick_wait: f64,
}

impl Stages {
    fn of(t: &Trace, command_ns: Option<u64>) -> Stages {
        Stages {
            render: ms(t.image_sent_ns, t.camera_ns),
            image_hop: ms(t.image_received_ns, t.image_sent_ns),
            detect: ms(t.features_ns, t.image_received_ns),
            features_hop: ms(t.features_received_ns, t.features_ns),
            infer: ms(t.action_ns, t.features_received_ns),
            action_hop: ms(t.action_received_ns, t.action_ns),
            arbiter: command_ns.map(|c| ms(c, t.action_received_ns)),
            tick_wait: ms(t.command_ns, t.action_received_ns),
        }
    }

    fn camera_to_action(&self) -> f64 {
        self.render + self.image_hop + self.detect + self.features_hop + self.infer
    }

    fn total(&self) -> Option<f64> {
        self.arbiter
            .map(|a| self.camera_to_action() + self.action_hop + a)
    }

    /// Everything but rendering, detection and inference.
    fn beyond_compute(&self) -> Option<f64> {
        self.total()
            .map(|t| t - self.render - self.detect - self.infer)
    }
}

fn complete(t: &Trace) -> bool {
    [
        t.camera_ns,
        t.image_sent_ns,
        t.image_received_ns,
        t.features_ns,
        t.features_received_ns,
        t.action_ns,
        t.action_received_ns,
        t.command_ns,
    ]
    .iter()
    .all(|s| *s > 0)
}

/// Each action once (the first tick that carries it), with the command made from it.
fn analyse(report: &ProbeReport) -> Vec<Stages> {
    let mut commands = report.commands.clone();
    commands.sort_by_key(|c| c.stamp_ns);
    let mut seen = std::collections::HashSet::new();
    report
        .ticks
        .iter()
        .filter(|t| seen.insert((t.trace.camera_ns, t.trace.action_ns)))
        .map(|t| {
            let received = t.trace.action_received_ns;
            let from = commands.partition_point(|c| c.stamp_ns < received);
            let command = commands[from..]
                .iter()
                .take_while(|c| c.stamp_ns.saturating_sub(received) <= MATCH_WITHIN_NS)
                .find(|c| c.velocity == t.policy_command)
                .map(|c| c.stamp_ns);
            Stages::of(&t.trace, command)
        })
        .collect()
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-flow -p hitl-bench` and run `target/release/hitl-bench chain`.");
    }
    let measure = Duration::try_from_secs_f64(args.seconds)
        .ok()
        .filter(|d| !d.is_zero() && d.as_secs() < 3600)
        .ok_or_else(|| anyhow::anyhow!("--seconds must be in (0, 3600)"))?;
    anyhow::ensure!(
        (0.0..600.0).contains(&args.warmup_s),
        "--warmup-s must be in [0, 600)"
    );
    crate::exe::hitl_flow()?;
    let shipped = flows::load(&args.flow)?;
    let arbiter = flows::of_kind(&shipped, "arbiter")?.id.clone();
    let mut scratch = Scratch::new("chain")?;
    if args.keep {
        scratch.keep();
    }
    let report_path = scratch.path("chain.json");
    let base = shipped.base_dir();
    let mut operators: serde_json::Map<String, serde_json::Value> = shipped
        .operators
        .iter()
        .map(|op| (op.id.clone(), flows::operator(op, &base, |_| true)))
        .collect();
    let every = Some(InputMode::Every);
    operators.insert(
        PROBE.into(),
        json!({
            "run": [
                crate::exe::bench()?.display().to_string(),
                "chain-probe",
                "--seconds", args.seconds.to_string(),
                "--warmup-s", args.warmup_s.to_string(),
                "--report", report_path.display().to_string(),
            ],
            "inputs": {
                "tick": flows::input(&format!("{arbiter}/tick"), every, Some(4096)),
                "command": flows::input(&format!("{arbiter}/command"), every, Some(4096)),
            },
        }),
    );
    let file = scratch.path("chain.yaml");
    let mut flow = json!({ "name": "bench-chain", "operators": operators });
    if let Some(zenoh) = &shipped.zenoh {
        flow["zenoh"] = zenoh.clone();
    }
    flows::write(&file, &flow)?;
    let _router = hitl_launch::up::host_router(args.port)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .ok_or_else(|| anyhow::anyhow!("port {} is taken; pass --port", args.port))?;
    let budget = measure + Duration::try_from_secs_f64(args.warmup_s)? + Duration::from_secs(90);
    eprintln!(
        "running {} for {:.0} s after a {:.0} s warm-up…",
        args.flow.display(),
        args.seconds,
        args.warmup_s
    );
    let measured = (|| {
        let mut up = Up::start(&file, args.port, PROBE, budget + Duration::from_secs(60))?;
        let report: ProbeReport = flows::wait_report(&mut up, &report_path, budget)?;
        up.wait(Duration::from_secs(60))?;
        anyhow::Ok(report)
    })();
    let report = match measured {
        Ok(report) => report,
        Err(e) => {
            scratch.keep();
            return Err(e);
        }
    };
    let stages = analyse(&report);
    if stages.len() < 10 {
        scratch.keep();
        anyhow::bail!(
            "only {} policy actions in {:.0} s: the policy had control in {} of {} ticks — the \
             flow did not fly on the policy (see its log)",
            stages.len(),
            report.seconds,
            report.policy_ticks,
            report.ticks_seen
        );
    }
    print_table(&report, &stages);
    Ok(ExitCode::SUCCESS)
}

fn print_table(report: &ProbeReport, stages: &[Stages]) {
    let column = |f: &dyn Fn(&Stages) -> Option<f64>| -> Summary {
        Summary::of(&stages.iter().filter_map(f).collect::<Vec<_>>())
    };
    let rows: [(&str, &str, Summary); 11] = [
        ("render", "image_sent − camera", column(&|s| Some(s.render))),
        (
            "image hop",
            "image_received − image_sent",
            column(&|s| Some(s.image_hop)),
        ),
        (
            "detect",
            "features − image_received",
            column(&|s| Some(s.detect)),
        ),
        (
            "features hop",
            "features_received − features",
            column(&|s| Some(s.features_hop)),
        ),
        (
            "infer",
            "action − features_received",
            column(&|s| Some(s.infer)),
        ),
        (
            "action hop",
            "action_received − action",
            column(&|s| Some(s.action_hop)),
        ),
        (
            "arbiter",
            "command made from the action − action_received",
            column(&|s| s.arbiter),
        ),
        ("**total**", "command − camera", column(&|s| s.total())),
        (
            "camera → action",
            "action − camera",
            column(&|s| Some(s.camera_to_action())),
        ),
        (
            "beyond compute",
            "total − render − detect − infer",
            column(&|s| s.beyond_compute()),
        ),
        (
            "(timer tick's wait)",
            "tick's command − action_received",
            column(&|s| Some(s.tick_wait)),
        ),
    ];
    println!("| stage | measured as | p50 (ms) | p90 (ms) | max (ms) |");
    println!("|---|---|---|---|---|");
    for (stage, what, s) in &rows {
        println!(
            "| {stage} | {what} | {:.2} | {:.2} | {:.2} |",
            s.p50, s.p90, s.max
        );
    }
    let beyond = rows[9].2;
    let matched = stages.iter().filter(|s| s.arbiter.is_some()).count();
    println!();
    println!(
        "{} policy actions in {:.0} s ({matched} matched to their command); {} of {} ticks had \
         the policy in control. Budget: beyond compute ≤ {BUDGET_BEYOND_COMPUTE_MS} ms at p50: \
         {:.2} ms {}.",
        stages.len(),
        report.seconds,
        report.policy_ticks,
        report.ticks_seen,
        beyond.p50,
        mark(beyond.p50 <= BUDGET_BEYOND_COMPUTE_MS)
    );
}

enum Ev {
    Tick(ControlTick),
    Command(VehicleCommand),
}

pub fn probe(args: ProbeArgs) -> anyhow::Result<ExitCode> {
    let node = Node::from_env()?;
    let mut events = node.events::<Ev>();
    events.input("command", Ev::Command)?;
    events.input("tick", Ev::Tick)?;
    let warmup = Duration::try_from_secs_f64(args.warmup_s)?;
    let seconds = Duration::try_from_secs_f64(args.seconds)?;
    // Until the policy first drives, then the warm-up, then the measurement.
    let first_deadline = Instant::now() + Duration::from_secs(120);
    let mut start: Option<Instant> = None;
    let mut report = ProbeReport::default();
    loop {
        let now = Instant::now();
        let measuring = start.is_some_and(|s| now >= s);
        if start.is_some_and(|s| now >= s + seconds) {
            break;
        }
        anyhow::ensure!(
            start.is_some() || now < first_deadline,
            "the policy did not drive within 120 s"
        );
        let Some(event) = events.next_timeout(Duration::from_millis(100)) else {
            anyhow::ensure!(events.is_running(), "stopped");
            continue;
        };
        match event.value {
            Ev::Tick(tick) => {
                let policy = tick.source == ControlSource::Policy;
                if policy && start.is_none() {
                    start = Some(Instant::now() + warmup);
                }
                if !measuring {
                    continue;
                }
                report.ticks_seen += 1;
                report.policy_ticks += u64::from(policy);
                if let (true, Some(policy_command)) = (policy, tick.policy_command) {
                    if complete(&tick.trace) {
                        report.ticks.push(TickRecord {
                            trace: tick.trace,
                            policy_command,
                        });
                    }
                }
            }
            Ev::Command(command) => {
                if measuring && command.source == ControlSource::Policy {
                    report.commands.push(CommandRecord {
                        stamp_ns: command.header.stamp_ns,
                        velocity: command.velocity,
                    });
                }
            }
        }
    }
    report.seconds = args.seconds;
    flows::write_report(&args.report, &report)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn v(vx_m_s: f64) -> Velocity {
        Velocity {
            vx_m_s,
            ..Velocity::default()
        }
    }

    fn trace(camera_ms: u64) -> Trace {
        let at = |offset: u64| (camera_ms + offset) * MS;
        Trace {
            camera_ns: at(0),
            image_sent_ns: at(15),
            image_received_ns: at(16),
            features_ns: at(25),
            features_received_ns: at(26),
            action_ns: at(27),
            action_received_ns: at(28),
            command_ns: at(40),
        }
    }

    #[test]
    fn each_action_once_with_the_command_made_from_it() {
        let report = ProbeReport {
            ticks: vec![
                TickRecord {
                    trace: trace(1000),
                    policy_command: v(0.5),
                },
                // The same action in the next tick: not counted again.
                TickRecord {
                    trace: Trace {
                        command_ns: 1060 * MS,
                        ..trace(1000)
                    },
                    policy_command: v(0.5),
                },
                TickRecord {
                    trace: trace(2000),
                    policy_command: v(0.7),
                },
            ],
            commands: vec![
                // A timer command with the previous velocity, then the action's own.
                CommandRecord {
                    stamp_ns: 1028 * MS + 100_000,
                    velocity: v(0.4),
                },
                CommandRecord {
                    stamp_ns: 1028 * MS + 300_000,
                    velocity: v(0.5),
                },
                // No command for the second action.
            ],
            ..ProbeReport::default()
        };
        let stages = analyse(&report);
        assert_eq!(stages.len(), 2);
        let s = stages[0];
        assert_eq!((s.render, s.image_hop, s.detect), (15.0, 1.0, 9.0));
        assert_eq!((s.features_hop, s.infer, s.action_hop), (1.0, 1.0, 1.0));
        assert!((s.arbiter.unwrap() - 0.3).abs() < 1e-9);
        assert_eq!(s.tick_wait, 12.0);
        assert!((s.total().unwrap() - 28.3).abs() < 1e-9);
        assert!((s.beyond_compute().unwrap() - 3.3).abs() < 1e-9);
        assert_eq!(stages[1].arbiter, None);
        assert!(complete(&trace(5)));
        assert!(!complete(&Trace::default()));
    }
}
