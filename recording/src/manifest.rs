//! The run manifest (`manifest.json` in the run directory), rewritten as episodes end: what the
//! run holds, without opening a recording. `hitl-flow episodes`/`metrics` and training read it.

use std::collections::{BTreeMap, BTreeSet};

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
    pub kind: String,
    /// `ended`, `discarded`, or `unfinished` (the run stopped, or another began, first).
    pub end: String,
    /// The task's outcome (`success`, `timeout`, ...), as the episode's last event said.
    pub outcome: String,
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

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct InputEntry {
    pub r#type: String,
    #[serde(flatten)]
    pub seqs: Seqs,
    /// Messages that arrived but were dropped because the writer's queue was full.
    pub dropped: u64,
}
