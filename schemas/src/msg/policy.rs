use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Header, Trace};

/// One inference of a policy.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PolicyAction {
    pub header: Header,
    pub action: Vec<f32>,
    /// First 12 hex digits of the sha256 of the model file that produced this action.
    pub model_id: String,
    /// `seq` of the input this action answers.
    pub input_seq: u64,
    pub inference_us: u32,
    pub uncertainty: Option<f32>,
    /// The features' trace, extended by the policy's receipt and this action's time.
    #[serde(default)]
    pub trace: Trace,
}
message!(PolicyAction, crate::Delivery::Reliable, 64 << 10);

/// What model a policy operator is running, published on every change.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PolicyInfo {
    pub header: Header,
    pub model_id: String,
    pub model_name: String,
    pub input_names: Vec<String>,
    pub output_names: Vec<String>,
    pub loaded_at_ns: u64,
    /// Candidate running in shadow mode beside the active model, if any.
    pub shadow_model_id: Option<String>,
}
message!(PolicyInfo, crate::Delivery::Reliable, 64 << 10);
