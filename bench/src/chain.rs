//! `hitl-bench chain`: where a camera frame's time goes on its way to a vehicle command,
//! stage by stage, from the provenance chain each command carries (schemas `Chain`), in the
//! running sim flow.
//!
//! The shipped flow runs as it is (`hitl-flow up` of a copy with its file params made
//! absolute) with one more operator, the probe, on the arbiter's `command` output. After the
//! policy first drives and a warm-up, the probe keeps the chain of every command whose source
//! is the policy: the camera's exposure, then each operator's receipt and send — the sim's
//! rendering, the detector, the policy, the arbiter. A policy action becomes a command at once
//! and again on each timer tick until the next action; the first command made from an action
//! (the one its arrival made) is the one measured, so each action counts once and the timer's
//! wait is reported apart.

use std::{
    collections::{HashMap, HashSet},
    path::PathBuf,
    process::ExitCode,
    time::{Duration, Instant},
};

use hitl_schemas::{Chain, ControlSource, VehicleCommand};
use hitl_sdk::{InputMode, Node};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::{
    flows::{self, Scratch, Up},
    stats::{mark, Summary},
};

const PROBE: &str = "chain_probe";
/// The budget (docs/benchmarks.md): everything but the stages' own compute before the arbiter
/// (rendering, detection, inference), p50.
const BUDGET_BEYOND_COMPUTE_MS: f64 = 3.0;

/// Camera → vehicle command, per stage, in the running sim flow.
///
/// Runs --flow (the sim, the detector, the policy, the expert and the arbiter) for --seconds
/// and reports p50/p90/max of each stage of every policy action that became a command, read
/// from the command's provenance chain: each operator's own time and the wait before it (the
/// link and the queues).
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
    /// The chains of the policy's commands, in arrival order.
    chains: Vec<Chain>,
    /// Every command seen while measuring, and those whose source was the policy.
    commands_seen: u64,
    policy_commands: u64,
    seconds: f64,
}

/// One action's way: per hop, the wait before it and its own time, ms; and the timer's wait
/// (the first timer command made from the same action after this one, ms after the action's
/// receipt — `None` when the next action came first).
#[derive(Debug, Clone, PartialEq)]
struct Way {
    operators: Vec<String>,
    waited: Vec<f64>,
    took: Vec<f64>,
    tick_wait: Option<f64>,
}

impl Way {
    fn of(chain: &Chain, tick_wait: Option<f64>) -> Way {
        let stages = chain.stages();
        let ms = |ns: u64| ns as f64 / 1e6;
        Way {
            operators: stages.iter().map(|s| s.operator.to_string()).collect(),
            waited: stages.iter().map(|s| ms(s.waited_ns)).collect(),
            took: stages.iter().map(|s| ms(s.took_ns)).collect(),
            tick_wait,
        }
    }

    fn total(&self) -> f64 {
        self.waited.iter().chain(&self.took).sum()
    }

    /// Everything but the compute of the stages before the last (the arbiter): the links,
    /// the queues, and the arbiter turning an action into a command.
    fn beyond_compute(&self) -> f64 {
        let compute: f64 = self.took.iter().rev().skip(1).sum();
        self.total() - compute
    }
}

/// The action a policy command was made from: the policy's hop (its operator and seq), the
/// hop before the arbiter's.
fn action_of(chain: &Chain) -> Option<(&str, u64)> {
    let [.., action, _arbiter] = chain.hops.as_slice() else {
        return None;
    };
    Some((action.operator.as_str(), action.seq))
}

/// Each action once — its first command, the one its arrival made — among the chains of the
/// most common shape (the operators in order), with the timer's later command from the same
/// action as the tick wait.
fn analyse(report: &ProbeReport) -> Vec<Way> {
    let shape = |c: &Chain| -> Vec<String> { c.hops.iter().map(|h| h.operator.clone()).collect() };
    let mut shapes: HashMap<Vec<String>, usize> = HashMap::new();
    for chain in &report.chains {
        *shapes.entry(shape(chain)).or_default() += 1;
    }
    let Some(common) = shapes
        .into_iter()
        .filter(|(s, _)| s.len() >= 2)
        .max_by_key(|(_, n)| *n)
        .map(|(s, _)| s)
    else {
        return Vec::new();
    };
    let chains: Vec<&Chain> = report
        .chains
        .iter()
        .filter(|c| shape(c) == common)
        .collect();
    let mut later: HashMap<(&str, u64), u64> = HashMap::new();
    let mut seen = HashSet::new();
    let mut firsts = Vec::new();
    for chain in &chains {
        let (Some(action), Some(arbiter)) = (action_of(chain), chain.hops.last()) else {
            continue;
        };
        if seen.insert(action) {
            firsts.push((action, *chain));
        } else {
            let wait = arbiter.sent_ns.saturating_sub(arbiter.received_ns);
            later.entry(action).or_insert(wait);
        }
    }
    firsts
        .into_iter()
        .map(|(action, chain)| Way::of(chain, later.get(&action).map(|ns| *ns as f64 / 1e6)))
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
    let ways = analyse(&report);
    if ways.len() < 10 {
        scratch.keep();
        anyhow::bail!(
            "only {} policy actions in {:.0} s: {} of {} commands came from the policy — the \
             flow did not fly on the policy (see its log)",
            ways.len(),
            report.seconds,
            report.policy_commands,
            report.commands_seen
        );
    }
    print_table(&report, &ways);
    Ok(ExitCode::SUCCESS)
}

fn print_table(report: &ProbeReport, ways: &[Way]) {
    let column = |f: &dyn Fn(&Way) -> Option<f64>| -> Summary {
        Summary::of(&ways.iter().filter_map(f).collect::<Vec<_>>())
    };
    let operators = ways
        .first()
        .map(|w| w.operators.clone())
        .unwrap_or_default();
    let mut rows: Vec<(String, String, Summary)> = Vec::new();
    for (index, operator) in operators.iter().enumerate() {
        if index > 0 {
            rows.push((
                format!("→ {operator}"),
                format!("{operator} received − {} sent", operators[index - 1]),
                column(&|w| w.waited.get(index).copied()),
            ));
        }
        let what = if index == 0 {
            format!("{operator} sent − exposure")
        } else {
            format!("{operator} sent − {operator} received")
        };
        rows.push((
            operator.clone(),
            what,
            column(&|w| w.took.get(index).copied()),
        ));
    }
    let last = operators.last().cloned().unwrap_or_default();
    let beyond = column(&|w| Some(w.beyond_compute()));
    rows.push((
        "**total**".into(),
        format!("{last} sent − exposure"),
        column(&|w| Some(w.total())),
    ));
    rows.push((
        "beyond compute".into(),
        format!("total − each stage's own time before {last}"),
        beyond,
    ));
    rows.push((
        "(timer tick's wait)".into(),
        format!("{last}'s next timer command from the same action − its receipt"),
        column(&|w| w.tick_wait),
    ));
    println!("| stage | measured as | p50 (ms) | p90 (ms) | max (ms) |");
    println!("|---|---|---|---|---|");
    for (stage, what, s) in &rows {
        println!(
            "| {stage} | {what} | {:.2} | {:.2} | {:.2} |",
            s.p50, s.p90, s.max
        );
    }
    println!();
    println!(
        "{} policy actions in {:.0} s ({} policy commands of {} seen), each from its command's \
         chain ({}). Budget: beyond compute ≤ {BUDGET_BEYOND_COMPUTE_MS} ms at p50: {:.2} ms \
         {}.",
        ways.len(),
        report.seconds,
        report.policy_commands,
        report.commands_seen,
        operators.join(" → "),
        beyond.p50,
        mark(beyond.p50 <= BUDGET_BEYOND_COMPUTE_MS)
    );
}

pub fn probe(args: ProbeArgs) -> anyhow::Result<ExitCode> {
    let node = Node::from_env()?;
    let mut commands = node.input::<VehicleCommand>("command")?;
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
        let Some(command) = commands.recv_timeout(Duration::from_millis(100))? else {
            anyhow::ensure!(node.is_running(), "stopped");
            continue;
        };
        let policy = command.source == ControlSource::Policy;
        if policy && start.is_none() {
            start = Some(Instant::now() + warmup);
        }
        if !measuring {
            continue;
        }
        report.commands_seen += 1;
        if policy {
            report.policy_commands += 1;
            report.chains.push(command.chain);
        }
    }
    report.seconds = args.seconds;
    flows::write_report(&args.report, &report)?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use hitl_schemas::Hop;

    use super::*;

    const MS: u64 = 1_000_000;

    fn hop(operator: &str, seq: u64, received_ms: u64, sent_ms: u64) -> Hop {
        Hop {
            operator: operator.into(),
            seq,
            received_ns: received_ms * MS,
            sent_ns: sent_ms * MS,
        }
    }

    /// Exposure at `t`, then the sim, the detector, the policy (action `seq`) and the arbiter
    /// sending `after` ms after the action's receipt.
    fn chain(t: u64, seq: u64, after: u64) -> Chain {
        Chain::starting(t * MS)
            .extended(hop("sim", seq, 0, t + 15))
            .extended(hop("apriltag", seq, t + 16, t + 25))
            .extended(hop("policy", seq, t + 26, t + 27))
            .extended(hop("arbiter", 0, t + 28, t + 28 + after))
    }

    #[test]
    fn each_action_once_from_its_first_command_with_the_timers_wait_apart() {
        let report = ProbeReport {
            chains: vec![
                chain(1000, 1, 0),
                // The timer's command from the same action, 12 ms later: not a second action.
                chain(1000, 1, 12),
                chain(2000, 2, 0),
                // A command of another shape (the policy's chain without the detector).
                Chain::starting(5)
                    .extended(hop("policy", 9, 0, 6))
                    .extended(hop("arbiter", 0, 7, 8)),
            ],
            ..ProbeReport::default()
        };
        let ways = analyse(&report);
        assert_eq!(ways.len(), 2);
        let w = &ways[0];
        assert_eq!(w.operators, ["sim", "apriltag", "policy", "arbiter"]);
        assert_eq!(w.took, vec![15.0, 9.0, 1.0, 0.0]);
        assert_eq!(w.waited, vec![0.0, 1.0, 1.0, 1.0]);
        assert_eq!(w.total(), 28.0);
        assert_eq!(w.beyond_compute(), 3.0);
        assert_eq!(w.tick_wait, Some(12.0));
        assert_eq!(ways[1].tick_wait, None);
    }
}
