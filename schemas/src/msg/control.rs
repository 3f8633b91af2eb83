use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Chain, ControlSource, EpisodeKind, Header, Velocity};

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
    /// The `header.seq` of the command this tick sent, and its chain: what it was computed
    /// from (for a policy command the camera frame → features → action → command, with each
    /// stage's receipt and send), as the vehicle received it.
    #[serde(default)]
    pub command_seq: u64,
    #[serde(default)]
    pub command_chain: Chain,
}
message!(ControlTick, crate::Delivery::Stream, 64 << 10);
