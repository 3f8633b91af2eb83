use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, ControlSource, EpisodeKind, Header, Velocity};

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum InterventionCause {
    #[default]
    None,
    DeadmanRelease,
    StickOverride,
    PolicyStale,
    Requested,
}

/// One control tick of the arbiter (DESIGN §6): the record interventions are learned from.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ControlTick {
    pub header: Header,
    pub tick_id: u64,
    /// Arbiter state name, e.g. `"autonomous"`.
    pub state: String,
    pub episode_id: u64,
    pub source: ControlSource,
    pub deadman: bool,
    pub human_command: Velocity,
    /// Computed even while the human drives, so interventions can be learned from.
    pub policy_command: Option<Velocity>,
    pub executed_command: Velocity,
    pub intervention: bool,
    pub intervention_cause: InterventionCause,
    /// Demonstration or rollout; `None` between episodes.
    #[serde(default)]
    pub episode_kind: Option<EpisodeKind>,
    /// The human input the human command was computed from: its stamp and when the arbiter
    /// received it (0 when there was none).
    #[serde(default)]
    pub human_stamp_ns: u64,
    #[serde(default)]
    pub human_received_ns: u64,
    /// The camera frame → features → action chain behind the policy command, completed by the
    /// arbiter's receipt of the action (`action_received_ns`) and this tick's command
    /// (`command_ns`).
    #[serde(default)]
    pub trace: Trace,
}
message!(ControlTick, crate::Delivery::Stream, 64 << 10);

/// Stamps (ns since the Unix epoch) of one camera frame's way to a vehicle command, filled in
/// by each stage it passes, so photon-to-command latency is known per stage and per tick.
/// A stage that did not run leaves its stamp at 0.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Trace {
    /// The frame's time of exposure (the image's `header.stamp_ns`).
    pub camera_ns: u64,
    /// The frame was published (rendering or capture done).
    pub image_sent_ns: u64,
    /// The detector received the frame.
    pub image_received_ns: u64,
    /// The features were published.
    pub features_ns: u64,
    /// The policy received the features.
    pub features_received_ns: u64,
    /// The action was published.
    pub action_ns: u64,
    /// The arbiter received the action.
    pub action_received_ns: u64,
    /// The arbiter published the command the action became.
    pub command_ns: u64,
}
