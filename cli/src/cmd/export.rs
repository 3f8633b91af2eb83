//! `hitl-flow export RUN_DIR... --out FILE.npz`: the training set of recorded runs — one row per
//! control tick of every episode, with the observation, the human's sticks and the commands —
//! as one NPZ file NumPy and PyTorch read without hitl-flow (docs/recording.md).

mod episode;
mod npz;
mod rows;
mod topics;

use std::{
    path::{Path, PathBuf},
    process::ExitCode,
};

use hitl_recording::manifest::FileRole;
use indicatif::{ProgressBar, ProgressStyle};

use hitl_recording::runs::{self, Run};
use rows::EpisodeFile;

/// The export's `format` array: a reader refuses a format it does not know.
pub const FORMAT: i32 = 1;

/// Write the training set of recorded runs to one NPZ file.
///
/// One row per control tick (the arbiter's ControlTick, 50 Hz) in the runs' episode files —
/// never what happened between episodes (repositioning, Sleep). Each row has the tick's control
/// source, intervention and deadman flags, state, commands, and the latest Features
/// (`observation`), HumanInput (`human_axes`), PolicyAction and Gaze recorded at or before it.
/// Training reads the rows whose `source` is human (1): whole demonstrations and the
/// intervention segments of rollouts. The arrays are listed in docs/recording.md ("Exporting a
/// training set"); `numpy.load(FILE, allow_pickle=False)` opens the file.
///
/// A file whose writer died (a killed recorder) is read up to the damage, with a warning;
/// `hitl-flow recover FILE` makes a whole copy of it.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow export dataflows/recordings --out demos.npz   # every run in the directory\n  \
    hitl-flow export runs/a runs/b --out both.npz            # several runs of one flow\n  \
    python -c 'import numpy; d = numpy.load(\"demos.npz\", allow_pickle=False); print(d[\"observation\"].shape)'")]
pub struct Args {
    /// Run directories (each with a manifest.json), or directories of runs; all of one flow.
    #[arg(required = true, value_name = "RUN_DIR")]
    dirs: Vec<PathBuf>,
    /// The NPZ file to write (replaced if it exists; written beside it first, then renamed).
    #[arg(long, value_name = "FILE.npz")]
    out: PathBuf,
    /// The Features topic of the observation, when the recording has several
    /// (e.g. /apriltag/features).
    #[arg(long, value_name = "TOPIC")]
    observation: Option<String>,
    /// The HumanInput topic of `human_axes`, when the recording has several.
    #[arg(long, value_name = "TOPIC")]
    human: Option<String>,
    /// The PolicyAction topic of `policy_action`, when the recording has several.
    #[arg(long, value_name = "TOPIC")]
    policy: Option<String>,
    /// The Gaze topic of `gaze`, when the recording has several.
    #[arg(long, value_name = "TOPIC")]
    gaze: Option<String>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let runs = load_runs(&args.dirs)?;
    let listed = episode_files(&runs);
    let described = args
        .dirs
        .iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join(", ");
    anyhow::ensure!(
        !listed.is_empty(),
        "no episode files in {described}: the manifests list none (an episode file is written \
         from the arbiter's Started event to its Ended event; `hitl-flow episodes DIR` lists them)"
    );
    for (i, run) in runs.iter().enumerate() {
        if !listed.iter().any(|(r, ..)| *r == i) {
            eprintln!(
                "warning: {}: no episode files; it gives no rows",
                run.dir.display()
            );
        }
    }
    let total: u64 = listed.iter().map(|(_, path, ..)| file_len(path)).sum();
    let bar = progress(total);
    let mut files = Vec::new();
    let mut cut_short = 0;
    for (run, path, id, outcome, interventions) in listed {
        let name = format!("{}/{}", runs[run].manifest.run, file_name(&path));
        if !path.is_file() {
            warn(
                &bar,
                &format!(
                    "{}: listed in the manifest but missing; skipped",
                    path.display()
                ),
            );
            continue;
        }
        let start = bar.position();
        let recorded = episode::read(&path, &mut |read| bar.set_position(start + read))?;
        bar.set_position(start + recorded.walked.len);
        if !recorded.walked.whole {
            cut_short += 1;
            warn(&bar, &cut_short_warning(&path, &recorded.walked));
        }
        for (topic, (count, error)) in &recorded.undecodable {
            warn(
                &bar,
                &format!(
                    "{}: {count} messages on {topic} do not decode ({error}); left out",
                    path.display()
                ),
            );
        }
        files.push(EpisodeFile {
            run,
            name,
            episode_id: id,
            outcome,
            interventions,
            recorded,
        });
    }
    bar.finish_and_clear();

    let by_run: Vec<topics::RunFiles<'_>> = runs
        .iter()
        .enumerate()
        .map(|(i, run)| topics::RunFiles {
            dir: &run.dir,
            files: files
                .iter()
                .filter(|f| f.run == i)
                .map(|f| &f.recorded)
                .collect(),
        })
        .filter(|r| !r.files.is_empty())
        .collect();
    let flags = topics::Flags {
        observation: args.observation.as_deref(),
        human: args.human.as_deref(),
        policy: args.policy.as_deref(),
        gaze: args.gaze.as_deref(),
    };
    let chosen = topics::choose(&by_run, &flags)?;
    let table = rows::build(&files, &chosen)?;
    anyhow::ensure!(
        table.rows() > 0,
        "no episode ticks in {described}: its episode files hold no {} message",
        chosen.tick
    );

    let flow = runs[0].manifest.flow.clone();
    let run_names: Vec<String> = runs.iter().map(|r| r.manifest.run.clone()).collect();
    let mut npz = npz::Npz::create(&args.out)?;
    table.write(&mut npz, &flow, &run_names)?;
    npz.finish()?;
    println!(
        "exported {} rows ({} human) of {} episodes from {} run(s) of {flow} to {}{}",
        table.rows(),
        table.human_rows(),
        table.episode_outcome.len(),
        runs.len(),
        args.out.display(),
        if cut_short == 0 {
            String::new()
        } else {
            format!("; {cut_short} file(s) cut short, read up to the damage")
        }
    );
    Ok(ExitCode::SUCCESS)
}

/// Every run the arguments name, of one flow.
fn load_runs(dirs: &[PathBuf]) -> anyhow::Result<Vec<Run>> {
    let mut all: Vec<Run> = Vec::new();
    for dir in dirs {
        for run in runs::load(dir)? {
            if let Some(first) = all.first() {
                anyhow::ensure!(
                    run.manifest.flow == first.manifest.flow,
                    "{} is a run of the flow '{}', {} of '{}': a training set comes from one \
                     flow (export them separately)",
                    run.dir.display(),
                    run.manifest.flow,
                    first.dir.display(),
                    first.manifest.flow
                );
            }
            all.push(run);
        }
    }
    Ok(all)
}

/// (run index, path, episode id, outcome, interventions) of every episode file, in the order
/// the recorder opened them.
type Listed = (usize, PathBuf, Option<u64>, String, u64);

fn episode_files(runs: &[Run]) -> Vec<Listed> {
    let mut listed = Vec::new();
    for (index, run) in runs.iter().enumerate() {
        for file in &run.manifest.files {
            if file.role != FileRole::Episode {
                continue;
            }
            let episode = run.manifest.episodes.iter().find(|e| e.file == file.name);
            listed.push((
                index,
                run.dir.join(&file.name),
                file.episode_id.or(episode.map(|e| e.id)),
                episode
                    .map(|e| e.outcome.name().to_owned())
                    .unwrap_or_default(),
                episode.map_or(0, |e| e.interventions),
            ));
        }
    }
    listed
}

fn cut_short_warning(path: &Path, walked: &hitl_recording::walk::Walked) -> String {
    let why = walked
        .damage
        .clone()
        .unwrap_or_else(|| "it ends without a summary".into());
    format!(
        "{}: cut short ({why}); read {} chunks, {} messages, {} bytes at the end unreadable — \
         its writer died or is still writing; `hitl-flow recover {}` writes a whole copy",
        path.display(),
        walked.chunks,
        walked.messages,
        walked.unreadable(),
        path.display()
    )
}

fn file_len(path: &Path) -> u64 {
    std::fs::metadata(path).map_or(0, |m| m.len())
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// A bar over the bytes to read, on stderr and only on a terminal.
pub fn progress(total_bytes: u64) -> ProgressBar {
    let bar = ProgressBar::new(total_bytes);
    if let Ok(style) =
        ProgressStyle::with_template("{msg} [{bar:30}] {bytes}/{total_bytes} ({eta} left)")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message("reading");
    bar
}

/// One warning line, above the bar.
pub fn warn(bar: &ProgressBar, line: &str) {
    bar.suspend(|| eprintln!("warning: {line}"));
}
