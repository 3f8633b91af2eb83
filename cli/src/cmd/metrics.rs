//! `hitl-flow metrics DIR [--compare DIR2]`: how well the recorded episodes went — task
//! completion, collisions, SPL, how much the human flew — and, against another set, whether the
//! difference in completion is more than chance.

mod path;
mod stats;

use std::{path::PathBuf, process::ExitCode};

use hitl_recording::manifest::EpisodeEnd;
use hitl_schemas::TaskOutcome;

use hitl_recording::runs::{self, Run};

/// Task completion, collision rate, SPL, the share of ticks under human control and the human
/// samples of the recorded episodes; with --compare, the same for a second set and a
/// two-proportion z-test on completion.
///
/// DIR is a run directory or a directory of runs (docs/recording.md). Only episodes the task
/// judged count (success, collision, timeout, target lost); discarded, unfinished and aborted
/// ones — ended by a failsafe, an e-stop or the flow stopping — are counted apart. SPL (Anderson et al. 2018, as in the thesis §4.3.6)
/// is the mean of S·l/max(p, l): S 1 on success, p the flown path and l the straight line from
/// the episode's first pose to its last, from the sim's ground-truth poses in the recording.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow metrics dataflows/recordings\n  \
    hitl-flow metrics runs/interventions --compare runs/demonstrations")]
pub struct Args {
    /// A run directory, or a directory of runs.
    dir: PathBuf,
    /// A second set to compare with (its own column, and the z-test).
    #[arg(long, value_name = "DIR2")]
    compare: Option<PathBuf>,
}

/// The metrics of one set of runs.
#[derive(Debug, Default)]
struct Metrics {
    /// Episodes with the task's verdict.
    episodes: u64,
    /// Episodes that ended without one (aborted, discarded, unfinished).
    unjudged: u64,
    successes: u64,
    collisions: u64,
    spl_sum: f64,
    /// Episodes whose recording had poses for SPL.
    spl_episodes: u64,
    human_samples: u64,
    ticks: u64,
}

impl Metrics {
    fn of(runs: &[Run]) -> anyhow::Result<Metrics> {
        let mut m = Metrics::default();
        for run in runs {
            for e in &run.manifest.episodes {
                if e.end != EpisodeEnd::Ended
                    || matches!(e.outcome, TaskOutcome::Aborted | TaskOutcome::Running)
                {
                    m.unjudged += 1;
                    continue;
                }
                let success = e.outcome == TaskOutcome::Success;
                m.episodes += 1;
                m.successes += u64::from(success);
                m.collisions += u64::from(e.outcome == TaskOutcome::Collision);
                m.human_samples = m.human_samples.saturating_add(e.human_samples);
                m.ticks = m.ticks.saturating_add(e.ticks);
                let file = run.dir.join(&e.file);
                if let Some(flown) = path::of_file(&file)? {
                    m.spl_sum += stats::spl_term(success, flown.straight_m, flown.path_m);
                    m.spl_episodes += 1;
                }
            }
        }
        Ok(m)
    }

    fn rate(&self, count: u64) -> String {
        if self.episodes == 0 {
            return "—".into();
        }
        format!(
            "{:.1} % ({count}/{})",
            100.0 * count as f64 / self.episodes as f64,
            self.episodes
        )
    }

    fn column(&self) -> [String; 7] {
        let spl = if self.spl_episodes == 0 {
            "— (no poses recorded)".into()
        } else {
            format!("{:.3}", self.spl_sum / self.spl_episodes as f64)
        };
        let human = if self.ticks == 0 {
            "—".into()
        } else {
            format!(
                "{:.1} %",
                100.0 * self.human_samples as f64 / self.ticks as f64
            )
        };
        [
            self.episodes.to_string(),
            self.unjudged.to_string(),
            self.rate(self.successes),
            self.rate(self.collisions),
            spl,
            human,
            self.human_samples.to_string(),
        ]
    }
}

const ROWS: [&str; 7] = [
    "episodes judged by the task",
    "episodes without a verdict (aborted, discarded, unfinished)",
    "task completion",
    "collision rate",
    "SPL",
    "ticks under human control",
    "human samples",
];

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let first = Metrics::of(&runs::load(&args.dir)?)?;
    let Some(other_dir) = &args.compare else {
        println!("| metric | {} |", args.dir.display());
        println!("|---|---|");
        for (row, value) in ROWS.iter().zip(first.column()) {
            println!("| {row} | {value} |");
        }
        return Ok(ExitCode::SUCCESS);
    };
    let second = Metrics::of(&runs::load(other_dir)?)?;
    println!(
        "| metric | {} | {} |",
        args.dir.display(),
        other_dir.display()
    );
    println!("|---|---|---|");
    for ((row, a), b) in ROWS.iter().zip(first.column()).zip(second.column()) {
        println!("| {row} | {a} | {b} |");
    }
    println!();
    match stats::two_proportion_z(
        first.successes,
        first.episodes,
        second.successes,
        second.episodes,
    ) {
        Some((z, p)) => println!(
            "task completion, two-proportion z-test (two-sided, pooled): z = {z:.3}, p = {p:.4}{}",
            if p < 0.05 {
                " — a difference at the 5 % level"
            } else {
                " — not a difference at the 5 % level"
            }
        ),
        None => println!(
            "task completion, two-proportion z-test: not defined (a set without episodes, or \
             both all successes or all failures)"
        ),
    }
    Ok(ExitCode::SUCCESS)
}
