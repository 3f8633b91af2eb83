use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Delivery, Header, InterventionCause};

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TaskOutcome {
    #[default]
    Running,
    Success,
    Collision,
    Timeout,
    TargetLost,
    Aborted,
}

impl TaskOutcome {
    /// How the outcome reads in logs and summaries.
    pub fn name(self) -> &'static str {
        match self {
            TaskOutcome::Running => "running",
            TaskOutcome::Success => "success",
            TaskOutcome::Collision => "collision",
            TaskOutcome::Timeout => "timeout",
            TaskOutcome::TargetLost => "target lost",
            TaskOutcome::Aborted => "aborted",
        }
    }
}

/// The task's view of the current episode.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskStatus {
    pub header: Header,
    pub episode_id: u64,
    pub outcome: TaskOutcome,
    pub elapsed_s: f64,
    pub detail: String,
}
message!(TaskStatus, Delivery::Stream, 64 << 10);

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeEventKind {
    #[default]
    Started,
    Ended,
    Discarded,
    /// The human took control during a rollout (`cause` says why).
    InterventionStarted,
    /// The human handed control back to the policy.
    InterventionEnded,
    /// The recorder has the episode's data on disk (the arbiter's `Sleep` waits for this).
    Saved,
}

/// Who flies an episode: the human throughout, or the policy while the deadman is held.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeKind {
    #[default]
    Demonstration,
    Rollout,
}

impl EpisodeKind {
    pub fn name(self) -> &'static str {
        match self {
            EpisodeKind::Demonstration => "demonstration",
            EpisodeKind::Rollout => "rollout",
        }
    }
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct EpisodeEvent {
    pub header: Header,
    pub episode_id: u64,
    pub kind: EpisodeEventKind,
    pub outcome: TaskOutcome,
    /// Demonstration or rollout (set on every event of an episode).
    #[serde(default)]
    pub episode_kind: EpisodeKind,
    /// For intervention events: why the human took over.
    #[serde(default)]
    pub cause: InterventionCause,
}
message!(EpisodeEvent, Delivery::Control, 64 << 10);
