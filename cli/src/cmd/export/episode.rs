//! What the export needs from one episode file: per topic, the control ticks, features, human
//! inputs, policy actions and gaze it holds, each with its log time (when the recorder received
//! it) — read up to the damage when its writer died.

use std::{
    collections::{BTreeMap, BTreeSet},
    path::Path,
};

use anyhow::Context;
use hitl_schemas::{
    ControlSource, ControlTick, EpisodeKind, Features, FilteredGaze, Gaze, GazeLabel, HumanInput,
    PolicyAction, Velocity,
};
use mcap::records::Record;

use hitl_recording::walk::{self, Walked};

/// The messages of one type on one topic, in the order they were recorded.
pub type Series<T> = BTreeMap<String, Vec<(u64, T)>>;

/// What one control tick contributes to its row.
#[derive(Debug, Clone)]
pub struct Tick {
    pub stamp_ns: u64,
    pub episode_id: u64,
    pub episode_kind: i8,
    pub source: i8,
    pub intervention: bool,
    pub deadman: bool,
    pub state: String,
    pub human_command: [f32; 4],
    pub executed_command: [f32; 4],
}

#[derive(Debug, Clone)]
pub struct Observation {
    pub values: Vec<f32>,
    pub valid: bool,
}

#[derive(Debug, Clone, Copy)]
pub struct Gazed {
    pub xy: [f32; 2],
    pub valid: bool,
}

/// One episode file, read.
#[derive(Debug, Default)]
pub struct Recorded {
    pub ticks: Series<Tick>,
    pub features: Series<Observation>,
    /// The `names` of each Features topic's first message, and the first that differed.
    pub feature_names: BTreeMap<String, Vec<String>>,
    pub feature_names_changed: BTreeMap<String, Vec<String>>,
    pub human: Series<[f32; 4]>,
    pub policy: Series<Vec<f32>>,
    /// Gaze and FilteredGaze topics alike: a FilteredGaze sample is valid only in a fixation.
    pub gaze: Series<Gazed>,
    /// Which of the `gaze` topics are FilteredGaze (a `gaze_filter`'s labels).
    pub filtered_gaze: BTreeSet<String>,
    /// Per topic: messages that did not decode as their channel's `hitl.type`, and why.
    pub undecodable: BTreeMap<String, (u64, String)>,
    pub walked: Walked,
}

/// Reads `path`; `progress` is told how many of its bytes have been read.
pub fn read(path: &Path, progress: &mut dyn FnMut(u64)) -> anyhow::Result<Recorded> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut recorded = Recorded::default();
    // Channel id → (topic, hitl.type), as channels are read.
    let mut channels: BTreeMap<u16, (String, String)> = BTreeMap::new();
    let walked = walk::walk::<anyhow::Error>(
        &bytes,
        &mut |record| {
            match record {
                Record::Channel(channel) => {
                    let kind = channel
                        .metadata
                        .get("hitl.type")
                        .cloned()
                        .unwrap_or_default();
                    channels.insert(channel.id, (channel.topic, kind));
                }
                Record::Message { header, data } => {
                    if let Some((topic, kind)) = channels.get(&header.channel_id) {
                        recorded.add(topic, kind, header.log_time, &data);
                    }
                }
                _ => {}
            }
            Ok(())
        },
        progress,
    )
    .with_context(|| path.display().to_string())?;
    recorded.walked = walked;
    Ok(recorded)
}

impl Recorded {
    fn add(&mut self, topic: &str, kind: &str, log_time: u64, json: &[u8]) {
        let result = match kind {
            "ControlTick" => {
                decode(json).map(|t: ControlTick| push(&mut self.ticks, topic, log_time, tick(t)))
            }
            "Features" => decode(json).map(|f: Features| self.add_features(topic, log_time, f)),
            "HumanInput" => decode(json).map(|h: HumanInput| {
                let axes = [0, 1, 2, 3].map(|i| h.axis(i));
                push(&mut self.human, topic, log_time, axes)
            }),
            "PolicyAction" => decode(json)
                .map(|p: PolicyAction| push(&mut self.policy, topic, log_time, p.action)),
            "Gaze" => decode(json).map(|g: Gaze| {
                let gazed = Gazed {
                    xy: [g.x, g.y],
                    valid: g.valid,
                };
                push(&mut self.gaze, topic, log_time, gazed)
            }),
            "FilteredGaze" => decode(json).map(|g: FilteredGaze| {
                // The training target is where the eye rested: fixations only (thesis §4).
                let gazed = Gazed {
                    xy: [g.x, g.y],
                    valid: g.valid && g.label == GazeLabel::Fixation,
                };
                self.filtered_gaze.insert(topic.to_owned());
                push(&mut self.gaze, topic, log_time, gazed)
            }),
            _ => Ok(()),
        };
        if let Err(e) = result {
            let entry = self
                .undecodable
                .entry(topic.to_owned())
                .or_insert_with(|| (0, e.to_string()));
            entry.0 += 1;
        }
    }

    fn add_features(&mut self, topic: &str, log_time: u64, features: Features) {
        match self.feature_names.get(topic) {
            None => {
                self.feature_names.insert(topic.to_owned(), features.names);
            }
            Some(names) if *names != features.names => {
                self.feature_names_changed
                    .entry(topic.to_owned())
                    .or_insert(features.names);
            }
            Some(_) => {}
        }
        let observation = Observation {
            values: features.values,
            valid: features.valid,
        };
        push(&mut self.features, topic, log_time, observation);
    }
}

fn decode<T: serde::de::DeserializeOwned>(json: &[u8]) -> serde_json::Result<T> {
    serde_json::from_slice(json)
}

fn push<T>(series: &mut Series<T>, topic: &str, log_time: u64, item: T) {
    series
        .entry(topic.to_owned())
        .or_default()
        .push((log_time, item));
}

fn tick(t: ControlTick) -> Tick {
    Tick {
        stamp_ns: t.header.stamp_ns,
        episode_id: t.episode_id,
        episode_kind: match t.episode_kind {
            Some(EpisodeKind::Demonstration) => 0,
            Some(EpisodeKind::Rollout) => 1,
            None => -1,
        },
        source: source_code(t.source),
        intervention: t.intervention,
        deadman: t.deadman,
        state: t.state,
        human_command: velocity(&t.human_command),
        executed_command: velocity(&t.executed_command),
    }
}

/// The order of `source_names` in the export.
pub const SOURCE_NAMES: [&str; 6] = ["none", "human", "policy", "failsafe", "estop", "script"];

fn source_code(source: ControlSource) -> i8 {
    match source {
        ControlSource::None => 0,
        ControlSource::Human => 1,
        ControlSource::Policy => 2,
        ControlSource::Failsafe => 3,
        ControlSource::Estop => 4,
        ControlSource::Script => 5,
    }
}

fn velocity(v: &Velocity) -> [f32; 4] {
    [v.vx_m_s, v.vy_m_s, v.vz_m_s, v.yaw_rate_rad_s].map(|x| x as f32)
}
