//! The training set's rows: one per control tick of an episode file, with the latest features,
//! human input, policy action and gaze recorded at or before it (by the recorder's log time, the
//! one clock all of them share), and the arrays they become (docs/recording.md).

use std::collections::BTreeMap;

use super::{
    episode::{Recorded, SOURCE_NAMES},
    npz::Npz,
    topics::Chosen,
};

/// One episode file to export, read, with what the manifest says of its episode.
pub struct EpisodeFile {
    /// Index into the runs.
    pub run: usize,
    /// `run/episode-000001.mcap`, for messages.
    pub name: String,
    pub episode_id: Option<u64>,
    pub outcome: String,
    pub interventions: u64,
    pub recorded: Recorded,
}

/// The arrays of the export, column by column (multi-column arrays flattened row by row).
#[derive(Debug, Default)]
pub struct Table {
    pub tick_ns: Vec<i64>,
    pub run: Vec<i32>,
    pub episode_id: Vec<i64>,
    pub episode_kind: Vec<i8>,
    pub source: Vec<i8>,
    pub intervention: Vec<bool>,
    pub deadman: Vec<bool>,
    pub state: Vec<i8>,
    pub observation: Vec<f32>,
    pub observation_valid: Vec<bool>,
    pub human_axes: Vec<f32>,
    pub human_command: Vec<f32>,
    pub executed_command: Vec<f32>,
    pub policy_action: Vec<f32>,
    /// x, y and valid per row, only when the recording has a Gaze topic.
    pub gaze: Option<(Vec<f32>, Vec<bool>)>,
    pub observation_names: Vec<String>,
    pub policy_width: usize,
    pub state_names: Vec<String>,
    pub episodes: Vec<i64>,
    pub episode_outcome: Vec<String>,
    pub episode_interventions: Vec<i32>,
}

impl Table {
    pub fn rows(&self) -> usize {
        self.tick_ns.len()
    }

    pub fn human_rows(&self) -> usize {
        self.source.iter().filter(|s| **s == 1).count()
    }
}

/// The latest item of a series at or before a time, for times that only grow.
struct Latest<'a, T> {
    series: &'a [(u64, T)],
    next: usize,
}

impl<'a, T> Latest<'a, T> {
    fn new(series: Option<&'a Vec<(u64, T)>>) -> Self {
        Latest {
            series: series.map_or(&[], Vec::as_slice),
            next: 0,
        }
    }

    fn at(&mut self, time: u64) -> Option<&'a T> {
        while self.series.get(self.next).is_some_and(|(t, _)| *t <= time) {
            self.next += 1;
        }
        self.next.checked_sub(1).map(|i| &self.series[i].1)
    }
}

pub fn build(files: &[EpisodeFile], chosen: &Chosen) -> anyhow::Result<Table> {
    let (names, names_from) = observation_names(files, chosen)?;
    let width = names.len();
    let policy_width = policy_width(files, chosen)?;
    let mut table = Table {
        observation_names: names,
        policy_width,
        gaze: chosen.gaze.as_ref().map(|_| Default::default()),
        ..Table::default()
    };
    let mut states: BTreeMap<String, i8> = BTreeMap::new();
    for file in files {
        let r = &file.recorded;
        let Some(ticks) = r.ticks.get(&chosen.tick) else {
            continue;
        };
        let mut features = Latest::new(r.features.get(&chosen.features));
        let mut human = Latest::new(chosen.human.as_ref().and_then(|t| r.human.get(t)));
        let mut policy = Latest::new(chosen.policy.as_ref().and_then(|t| r.policy.get(t)));
        let mut gaze = Latest::new(chosen.gaze.as_ref().and_then(|t| r.gaze.get(t)));
        for (time, tick) in ticks {
            let state = match states.get(&tick.state) {
                Some(index) => *index,
                None => {
                    let index = i8::try_from(states.len()).map_err(|_| {
                        anyhow::anyhow!("{}: more than 127 arbiter states", file.name)
                    })?;
                    states.insert(tick.state.clone(), index);
                    index
                }
            };
            table
                .tick_ns
                .push(i64::try_from(tick.stamp_ns).unwrap_or(i64::MAX));
            table.run.push(i32::try_from(file.run).unwrap_or(i32::MAX));
            table
                .episode_id
                .push(i64::try_from(tick.episode_id).unwrap_or(i64::MAX));
            table.episode_kind.push(tick.episode_kind);
            table.source.push(tick.source);
            table.intervention.push(tick.intervention);
            table.deadman.push(tick.deadman);
            table.state.push(state);
            match features.at(*time) {
                Some(o) => {
                    anyhow::ensure!(
                        o.values.len() == width,
                        "{}: {} has {} feature values where {names_from} has {width}: the \
                         feature width must be the same in every episode (export runs of one \
                         detector configuration together)",
                        file.name,
                        chosen.features,
                        o.values.len()
                    );
                    table.observation.extend(&o.values);
                    table.observation_valid.push(o.valid);
                }
                None => {
                    table.observation.extend(std::iter::repeat_n(0.0, width));
                    table.observation_valid.push(false);
                }
            }
            table
                .human_axes
                .extend(human.at(*time).copied().unwrap_or([0.0; 4]));
            table.human_command.extend(tick.human_command);
            table.executed_command.extend(tick.executed_command);
            match policy.at(*time) {
                Some(action) => table.policy_action.extend(action),
                None => table
                    .policy_action
                    .extend(std::iter::repeat_n(f32::NAN, policy_width)),
            }
            if let Some((xy, valid)) = &mut table.gaze {
                let g = gaze.at(*time);
                xy.extend(g.map_or([0.0; 2], |g| g.xy));
                valid.push(g.is_some_and(|g| g.valid));
            }
        }
        if !ticks.is_empty() {
            let id = file.episode_id.unwrap_or(ticks[0].1.episode_id);
            table
                .episodes
                .push(i64::try_from(file.run).unwrap_or(i64::MAX));
            table.episodes.push(i64::try_from(id).unwrap_or(i64::MAX));
            table.episode_outcome.push(file.outcome.clone());
            table
                .episode_interventions
                .push(i32::try_from(file.interventions).unwrap_or(i32::MAX));
        }
    }
    let mut state_names = vec![String::new(); states.len()];
    for (name, index) in states {
        state_names[index as usize] = name;
    }
    table.state_names = state_names;
    Ok(table)
}

/// The features' names (so their width), the same in every file, and the file they came from.
fn observation_names(
    files: &[EpisodeFile],
    chosen: &Chosen,
) -> anyhow::Result<(Vec<String>, String)> {
    let topic = &chosen.features;
    let mut first: Option<(&Vec<String>, &str)> = None;
    for file in files {
        let r = &file.recorded;
        if let Some(changed) = r.feature_names_changed.get(topic) {
            anyhow::bail!(
                "{}: the names of {topic} changed within the episode (to {changed:?}); export \
                 needs one feature layout",
                file.name
            );
        }
        let Some(names) = r.feature_names.get(topic) else {
            continue;
        };
        match first {
            None => first = Some((names, &file.name)),
            Some((expected, from)) => anyhow::ensure!(
                names == expected,
                "{}: {topic} has the features {names:?}, {from} has {expected:?}: export runs of \
                 one feature layout together",
                file.name
            ),
        }
    }
    let (names, from) =
        first.ok_or_else(|| anyhow::anyhow!("no {topic} message in any episode"))?;
    Ok((names.clone(), from.to_owned()))
}

/// The width of the policy's actions (0 without a policy), the same in every file.
fn policy_width(files: &[EpisodeFile], chosen: &Chosen) -> anyhow::Result<usize> {
    let Some(topic) = &chosen.policy else {
        return Ok(0);
    };
    let mut first: Option<(usize, &str)> = None;
    for file in files {
        for (_, action) in file.recorded.policy.get(topic).into_iter().flatten() {
            match first {
                None => first = Some((action.len(), &file.name)),
                Some((width, from)) => anyhow::ensure!(
                    action.len() == width,
                    "{}: an action on {topic} has {} values, those in {from} have {width}: export \
                     runs of policies with one action layout together",
                    file.name,
                    action.len()
                ),
            }
        }
    }
    Ok(first.map_or(0, |(width, _)| width))
}

impl Table {
    /// Writes every array of the export format to `npz`.
    pub fn write(&self, npz: &mut Npz, flow: &str, runs: &[String]) -> anyhow::Result<()> {
        let n = self.rows() as u64;
        let f = self.observation_names.len() as u64;
        let e = self.episode_outcome.len() as u64;
        npz.array("tick_ns", &[n], &self.tick_ns)?;
        npz.array("run", &[n], &self.run)?;
        npz.array("episode_id", &[n], &self.episode_id)?;
        npz.array("episode_kind", &[n], &self.episode_kind)?;
        npz.array("source", &[n], &self.source)?;
        npz.array("intervention", &[n], &self.intervention)?;
        npz.array("deadman", &[n], &self.deadman)?;
        npz.array("state", &[n], &self.state)?;
        npz.array("observation", &[n, f], &self.observation)?;
        npz.array("observation_valid", &[n], &self.observation_valid)?;
        npz.array("human_axes", &[n, 4], &self.human_axes)?;
        npz.array("human_command", &[n, 4], &self.human_command)?;
        npz.array("executed_command", &[n, 4], &self.executed_command)?;
        let a = self.policy_width as u64;
        npz.array("policy_action", &[n, a], &self.policy_action)?;
        if let Some((xy, valid)) = &self.gaze {
            npz.array("gaze", &[n, 2], xy)?;
            npz.array("gaze_valid", &[n], valid)?;
        }
        npz.array("format", &[], &[super::FORMAT])?;
        npz.strings("runs", &[runs.len() as u64], runs)?;
        npz.strings("flow", &[], &[flow])?;
        npz.strings(
            "state_names",
            &[self.state_names.len() as u64],
            &self.state_names,
        )?;
        npz.strings("source_names", &[SOURCE_NAMES.len() as u64], &SOURCE_NAMES)?;
        npz.strings("observation_names", &[f], &self.observation_names)?;
        npz.strings("axis_names", &[4], &hitl_schemas::HumanInput::AXES)?;
        npz.array("episodes", &[e, 2], &self.episodes)?;
        npz.strings("episode_outcome", &[e], &self.episode_outcome)?;
        npz.array("episode_interventions", &[e], &self.episode_interventions)?;
        Ok(())
    }
}
