//! The contract between the launcher and an operator process: one JSON document in the
//! environment variable [`ENV_VAR`]. Python operators read the same document (`python/hitl_flow`).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::sdk::InputMode;

/// Environment variable that carries a [`Wiring`] as JSON.
pub const ENV_VAR: &str = "HITL_NODE";

/// Environment variable with the absolute path of the dataflow file an operator was started
/// from (`hitl-flow up` sets it for every operator), so a recorder can keep the flow with its
/// data. The one way an operator learns its flow file.
pub const DATAFLOW_ENV_VAR: &str = "HITL_DATAFLOW";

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
