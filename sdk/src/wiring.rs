//! The contract between the launcher and an operator process: one JSON document in the
//! environment variable [`ENV_VAR`]. Python operators read the same document (`python/hitl_flow`).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// How an input buffers messages the operator has not read yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum InputMode {
    /// Keep only the newest message: control inputs and images, where old data is worse than none.
    Latest,
    /// Keep every message, in order, up to the queue length (recorders, counters).
    Every,
}

/// Environment variable that carries a [`Wiring`] as JSON.
pub const ENV_VAR: &str = "HITL_NODE";

/// Environment variable with the absolute path of the dataflow file an operator was started
/// from (`hitl-flow up` sets it for every operator), so a recorder can keep the flow with its
/// data. The one way an operator learns its flow file.
pub const DATAFLOW_ENV_VAR: &str = "HITL_DATAFLOW";

/// Environment variable with every operator's `params:` of the flow, as one JSON object keyed by
/// operator id (`hitl-flow up` sets it beside [`DATAFLOW_ENV_VAR`]), so a recorder keeps what
/// each operator ran with without parsing the flow file itself.
pub const FLOW_PARAMS_ENV_VAR: &str = "HITL_FLOW_PARAMS";

/// Environment variable with what the command line changed in the flow (`--set`, `--params`,
/// `--var`), one JSON array of lines such as `"--set policy.model=x.onnx"`; set only when
/// something was, so a recording says its params are not the file's.
pub const FLOW_OVERRIDES_ENV_VAR: &str = "HITL_FLOW_OVERRIDES";

/// Everything an operator needs to join its flow.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Wiring {
    pub flow: String,
    pub operator: String,
    pub inputs: BTreeMap<String, InputWiring>,
    pub outputs: BTreeMap<String, OutputWiring>,
    /// The operator's `params:` from the YAML, as JSON.
    pub params: serde_json::Value,
    /// Zenoh configuration (JSON5-compatible JSON) for the operator's session.
    pub zenoh: serde_json::Value,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputWiring {
    /// Key expression to subscribe to.
    pub key: String,
    /// Message type name, when the producing output declares one.
    pub r#type: Option<String>,
    pub mode: InputMode,
    /// Queue length for `every` inputs.
    pub queue: usize,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputWiring {
    pub key: String,
    pub r#type: Option<String>,
}

/// Why the environment does not hold a usable wiring.
#[derive(Debug, thiserror::Error)]
pub enum WiringError {
    #[error(
        "{ENV_VAR} is not set: operators are started by `hitl-flow up FILE`, which wires them \
         (to run one by hand, copy the variable from `hitl-flow up --print-env FILE`)"
    )]
    Missing,
    #[error("{ENV_VAR} is not a valid wiring document: {0}")]
    Invalid(#[from] serde_json::Error),
}

impl Wiring {
    pub fn from_env() -> Result<Self, WiringError> {
        let text = std::env::var(ENV_VAR).map_err(|_| WiringError::Missing)?;
        Ok(serde_json::from_str(&text)?)
    }

    pub fn to_json(&self) -> String {
        // A Wiring holds only strings, maps and JSON values: serialising it cannot fail.
        serde_json::to_string(self).unwrap_or_default()
    }
}
