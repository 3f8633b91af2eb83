//! `hitl-flow episodes DIR`: the episodes of one recorded run, or of every run in a directory,
//! as a table — from the manifests alone, without opening a recording.

use std::{path::PathBuf, process::ExitCode};

use hitl_recording::manifest::EpisodeEnd;

/// List the recorded episodes: id, kind, outcome, duration, interventions, human samples, model.
///
/// DIR is a run directory (one `manifest.json`, as the recorder writes) or a directory of runs
/// (`dataflows/recordings/`), listed oldest first.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow episodes dataflows/recordings                                  # every run\n  \
    hitl-flow episodes dataflows/recordings/2026-12-15T01-29-56Z-sim-goto-tag  # one run")]
pub struct Args {
    /// A run directory, or a directory of runs.
    dir: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let runs = hitl_recording::runs::load(&args.dir)?;
    println!("| run | episode | kind | outcome | duration (s) | interventions | human samples | ticks | model | file |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for run in &runs {
        let manifest = &run.manifest;
        for e in &manifest.episodes {
            let outcome = match e.end {
                EpisodeEnd::Ended => e.outcome.name().to_owned(),
                end => format!("{} ({})", e.outcome.name(), end.name()),
            };
            let models: Vec<String> = e
                .models
                .iter()
                .map(|id| match manifest.models.get(id) {
                    Some(name) => format!("{id} ({name})"),
                    None => id.clone(),
                })
                .collect();
            println!(
                "| {} | {} | {} | {outcome} | {:.1} | {} | {} | {} | {} | {} |",
                manifest.run,
                e.id,
                e.kind.name(),
                e.duration_s,
                e.interventions,
                e.human_samples,
                e.ticks,
                if models.is_empty() {
                    "—".into()
                } else {
                    models.join(", ")
                },
                e.file
            );
        }
    }
    let total: usize = runs.iter().map(|r| r.manifest.episodes.len()).sum();
    eprintln!("{total} episodes in {} run(s)", runs.len());
    Ok(ExitCode::SUCCESS)
}
