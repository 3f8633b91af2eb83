use crate::{sdk::ParamsError, wiring::WiringError};

/// Everything that can go wrong inside an operator's use of the SDK.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Wiring(#[from] WiringError),
    #[error("params: {0}")]
    Params(#[from] ParamsError),
    #[error("zenoh: {0}")]
    Zenoh(zenoh::Error),
    #[error(
        "operator '{operator}' has no input '{name}' wired (wired: {wired}); add it under \
         `inputs:` in the dataflow"
    )]
    UnknownInput {
        operator: String,
        name: String,
        wired: String,
    },
    #[error("operator '{operator}' has no output '{name}' (declared: {declared})")]
    UnknownOutput {
        operator: String,
        name: String,
        declared: String,
    },
    #[error("'{port}' of operator '{operator}' carries {wired}, but the code uses it as {used}")]
    TypeMismatch {
        operator: String,
        port: String,
        wired: String,
        used: &'static str,
    },
    #[error(transparent)]
    Encode(#[from] hitl_schemas::EncodeError),
    /// An operator's own failure, described by the operator.
    #[error("{0}")]
    Failed(String),
}

impl From<zenoh::Error> for NodeError {
    fn from(error: zenoh::Error) -> Self {
        NodeError::Zenoh(error)
    }
}
