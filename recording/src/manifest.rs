//! The run manifest (`manifest.json` in the run directory), rewritten as episodes end: what the
//! run holds, without opening a recording. `hitl-flow episodes`/`metrics` and training read it.

use std::collections::{BTreeMap, BTreeSet};

use hitl_schemas::{EpisodeKind, TaskOutcome};
use serde::{Deserialize, Serialize};

use crate::gaps::Seqs;

/// The manifest's version: a reader refuses a version it does not know.
pub const FORMAT: u32 = 1;

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: u32,
    pub flow: String,
    /// The run directory's name.
    pub run: String,
    /// The recorder operator's id.
    pub recorder: String,
    pub started_ns: u64,
    /// Receipt time of the last message accounted for.
    pub updated_ns: u64,
    /// True once the recorder ended in order (every file closed).
    pub complete: bool,
    /// Every file of the run, in the order they were opened.
    pub files: Vec<FileEntry>,
    pub episodes: Vec<EpisodeEntry>,
    /// Per recorded input (`operator/output`): its type and what arrived or went missing.
    pub inputs: BTreeMap<String, InputEntry>,
    /// Models the flow reported (PolicyInfo): model id → name.
    pub models: BTreeMap<String, String>,
    /// Messages that arrived but did not decode as their input's type (all inputs; known when
    /// the recorder stops).
    #[serde(default)]
    pub undecodable: u64,
    /// What the command line changed in the flow (`--set policy.model=x.onnx`, in order): the
    /// params the run flew with are the file's with these applied.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub overrides: Vec<String>,
}

/// What a file holds: an episode, or what happened between episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FileRole {
    Episode,
    Between,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileEntry {
    /// File name inside the run directory.
    pub name: String,
    pub role: FileRole,
    pub episode_id: Option<u64>,
    /// Messages handed to the writer for this file, per input.
    pub queued: BTreeMap<String, u64>,
    /// Messages the writer wrote, per input (known once the file is closed).
    pub written: Option<BTreeMap<String, u64>>,
    /// True once the file was closed, flushed and synced.
    pub closed: bool,
    /// Why writing it failed (disk full, ...).
    pub error: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeEntry {
    pub id: u64,
    /// `demonstration` or `rollout`.
    pub kind: EpisodeKind,
    pub end: EpisodeEnd,
    /// The task's outcome, as the episode's last event said; written as its name (`success`,
    /// `target lost`, ...), which is what every recording since format 1 holds.
    #[serde(with = "outcome_by_name")]
    pub outcome: TaskOutcome,
    pub started_ns: u64,
    pub ended_ns: Option<u64>,
    pub duration_s: f64,
    /// InterventionStarted events.
    pub interventions: u64,
    /// Control ticks of this episode under human control.
    pub human_samples: u64,
    /// Control ticks of this episode.
    pub ticks: u64,
    /// Model ids whose actions arrived during the episode.
    pub models: BTreeSet<String>,
    pub file: String,
    /// True once the recorder acknowledged the episode as saved.
    pub saved: bool,
}

/// How an episode's recording ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeEnd {
    /// Its end event arrived: the episode is whole.
    Ended,
    /// The arbiter discarded it (its data is kept, marked so).
    Discarded,
    /// The run stopped, or another episode began, before its end event.
    Unfinished,
}

impl EpisodeEnd {
    pub fn name(self) -> &'static str {
        match self {
            EpisodeEnd::Ended => "ended",
            EpisodeEnd::Discarded => "discarded",
            EpisodeEnd::Unfinished => "unfinished",
        }
    }
}

/// [`TaskOutcome`] as [`TaskOutcome::name`] spells it, the manifest's form since format 1.
mod outcome_by_name {
    use hitl_schemas::TaskOutcome;
    use serde::{Deserialize, Deserializer, Serializer};

    const ALL: [TaskOutcome; 6] = [
        TaskOutcome::Running,
        TaskOutcome::Success,
        TaskOutcome::Collision,
        TaskOutcome::Timeout,
        TaskOutcome::TargetLost,
        TaskOutcome::Aborted,
    ];

    pub fn serialize<S: Serializer>(outcome: &TaskOutcome, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(outcome.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<TaskOutcome, D::Error> {
        let name = String::deserialize(d)?;
        ALL.into_iter()
            .find(|o| o.name() == name || o.name().replace(' ', "_") == name)
            .ok_or_else(|| serde::de::Error::custom(format!("unknown episode outcome {name:?}")))
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct InputEntry {
    pub r#type: String,
    #[serde(flatten)]
    pub seqs: Seqs,
    /// Messages that arrived but were dropped because the writer's queue was full.
    pub dropped: u64,
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    /// An episode entry as recorders before the enums wrote it (outcomes by name, with the
    /// space of `target lost`): it reads as the enums and writes back the same JSON.
    #[test]
    fn an_entry_written_with_strings_reads_and_writes_back_the_same() {
        for (kind, end, outcome) in [
            ("rollout", "ended", "target lost"),
            ("demonstration", "discarded", "success"),
            ("rollout", "unfinished", "running"),
            ("demonstration", "ended", "collision"),
        ] {
            let written = serde_json::json!({
                "id": 3, "kind": kind, "end": end, "outcome": outcome,
                "started_ns": 1, "ended_ns": 2, "duration_s": 1.5, "interventions": 1,
                "human_samples": 4, "ticks": 9, "models": ["abc"], "file": "episode-0003.mcap",
                "saved": true
            });
            let entry: EpisodeEntry = serde_json::from_value(written.clone()).unwrap();
            assert_eq!(entry.outcome.name(), outcome);
            assert_eq!(entry.end.name(), end);
            assert_eq!(entry.kind.name(), kind);
            assert_eq!(serde_json::to_value(&entry).unwrap(), written);
        }
    }

    #[test]
    fn an_unknown_outcome_is_an_error_naming_it() {
        let written = serde_json::json!({
            "id": 3, "kind": "rollout", "end": "ended", "outcome": "teleported",
            "started_ns": 1, "ended_ns": null, "duration_s": 0.0, "interventions": 0,
            "human_samples": 0, "ticks": 0, "models": [], "file": "f", "saved": false
        });
        let error = serde_json::from_value::<EpisodeEntry>(written).unwrap_err();
        assert!(error.to_string().contains("teleported"), "{error}");
    }
}
