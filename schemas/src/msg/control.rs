use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, ControlSource, Header, Velocity};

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
}
message!(ControlTick);
