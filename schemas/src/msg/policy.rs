use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Blob, Chain, Header};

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
    /// The features' chain, extended by the policy's hop.
    #[serde(default)]
    pub chain: Chain,
}
message!(chained PolicyAction, crate::Delivery::Stream, 64 << 10);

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

/// The model a policy operator has just made its running one, file and all: what flew travels
/// with the data (the recorder attaches it to its files), also when it was hot-swapped in and
/// exists on no disk of the ground station.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ModelFile {
    pub header: Header,
    /// First 12 hex digits of the file's sha256, as in [`PolicyAction::model_id`].
    pub model_id: String,
    pub model_name: String,
    /// Where it came from: the params' path, `policy load`'s file, or the watched directory.
    pub source: String,
    /// The ONNX file's bytes.
    pub onnx: Blob,
}
// Models are files, not control messages: room for a large network.
message!(ModelFile, crate::Delivery::Reliable, 256 << 20);
