//! Which recorded topics the export reads, by their channels' `hitl.type`: the one ControlTick
//! topic, the Features topic (the observation), and the HumanInput, PolicyAction and Gaze (or
//! FilteredGaze) topics when there are any. Where a type has several topics, a flag chooses.

use std::{collections::BTreeSet, path::Path};

use super::episode::{Recorded, Series};

/// The topics chosen, the same for every run.
#[derive(Debug)]
pub struct Chosen {
    pub tick: String,
    pub features: String,
    pub human: Option<String>,
    pub policy: Option<String>,
    pub gaze: Option<String>,
}

/// The topic flags of the command line (`/operator/output` or `operator/output`).
#[derive(Debug, Default)]
pub struct Flags<'a> {
    pub observation: Option<&'a str>,
    pub human: Option<&'a str>,
    pub policy: Option<&'a str>,
    pub gaze: Option<&'a str>,
}

/// One run's episode files, read.
pub struct RunFiles<'a> {
    pub dir: &'a Path,
    pub files: Vec<&'a Recorded>,
}

pub fn choose(runs: &[RunFiles<'_>], flags: &Flags<'_>) -> anyhow::Result<Chosen> {
    for run in runs {
        let has = |series: fn(&Recorded) -> bool| run.files.iter().any(|r| series(r));
        anyhow::ensure!(
            has(|r| !r.ticks.is_empty()),
            "{}: no ControlTick in its episode files — the training rows are the arbiter's \
             control ticks (channel metadata hitl.type = ControlTick), so export needs a flow \
             with an arbiter whose `tick` output the recorder records (inputs: {{ all: \"**\" }})",
            run.dir.display()
        );
        anyhow::ensure!(
            has(|r| !r.features.is_empty()),
            "{}: no Features in its episode files — the observation of every row is the \
             latest Features message (a detector's output, e.g. apriltag/features); record it",
            run.dir.display()
        );
    }
    let all: Vec<&Recorded> = runs.iter().flat_map(|r| r.files.iter().copied()).collect();
    let tick = one("ControlTick", &topics(&all, |r| &r.ticks), None, "")?;
    let features = one(
        "Features",
        &topics(&all, |r| &r.features),
        flags.observation,
        "--observation",
    )?;
    let (Some(tick), Some(features)) = (tick, features) else {
        anyhow::bail!("no ControlTick or no Features in the episode files");
    };
    Ok(Chosen {
        tick,
        features,
        human: one(
            "HumanInput",
            &topics(&all, |r| &r.human),
            flags.human,
            "--human",
        )?,
        policy: one(
            "PolicyAction",
            &topics(&all, |r| &r.policy),
            flags.policy,
            "--policy",
        )?,
        gaze: gaze(&all, flags.gaze)?,
    })
}

/// The gaze topic: the one `--gaze` names, else a FilteredGaze topic (fixations, the training
/// target) over raw Gaze, else the only Gaze topic.
fn gaze(all: &[&Recorded], flag: Option<&str>) -> anyhow::Result<Option<String>> {
    let filtered: BTreeSet<String> = all
        .iter()
        .flat_map(|r| r.filtered_gaze.iter().cloned())
        .collect();
    if flag.is_none() && !filtered.is_empty() {
        return one("FilteredGaze", &filtered, None, "--gaze");
    }
    one("Gaze", &topics(all, |r| &r.gaze), flag, "--gaze")
}

fn topics<T>(all: &[&Recorded], series: impl Fn(&Recorded) -> &Series<T>) -> BTreeSet<String> {
    all.iter().flat_map(|r| series(r).keys().cloned()).collect()
}

/// The topic of type `kind`: the one the flag names, or the only one; `None` when there is none.
fn one(
    kind: &str,
    candidates: &BTreeSet<String>,
    flag: Option<&str>,
    flag_name: &str,
) -> anyhow::Result<Option<String>> {
    let list = || candidates.iter().cloned().collect::<Vec<_>>().join(", ");
    if let Some(asked) = flag {
        let topic = format!("/{}", asked.trim_start_matches('/'));
        anyhow::ensure!(
            candidates.contains(&topic),
            "{flag_name} {asked}: no {kind} topic {topic} in the episode files ({})",
            if candidates.is_empty() {
                format!("they have no {kind} at all")
            } else {
                format!("they have {}", list())
            }
        );
        return Ok(Some(topic));
    }
    match candidates.len() {
        0 => Ok(None),
        1 => Ok(candidates.iter().next().cloned()),
        _ if flag_name.is_empty() => anyhow::bail!(
            "the episode files have several {kind} topics ({}); export reads exactly one",
            list()
        ),
        _ => anyhow::bail!(
            "the episode files have several {kind} topics ({}): choose one with {flag_name} TOPIC",
            list()
        ),
    }
}
