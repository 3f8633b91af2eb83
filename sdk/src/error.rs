use crate::{wiring::WiringError, ParamsError};

/// Everything that can go wrong inside an operator's use of the SDK.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Wiring(#[from] WiringError),
    #[error(
        "HITL_CLOCK is not a valid clock document ({0}); it is written by `hitl-flow up` for \
         a `clock: sim` flow (copy it from `hitl-flow up --print-env FILE`)"
    )]
    ClockWiring(serde_json::Error),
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
    /// An operator's own failure, as the operator's typed error (its source chain kept).
    #[error(transparent)]
    Operator(Box<dyn std::error::Error + Send + Sync + 'static>),
    /// An operator's failure that a restart cannot mend (a full disk stays full): the process
    /// exits with [`NodeError::EXIT_NO_RESTART`] and the launcher gives up on it at once, whatever
    /// its restart policy — restarting would only repeat the failure (and, for a recorder, let
    /// the flow go on unrecorded meanwhile).
    #[error(transparent)]
    Permanent(Box<dyn std::error::Error + Send + Sync + 'static>),
    /// The SDK could not start one of its own threads (signals, a timer).
    #[error("cannot start the {what} thread: {source}")]
    Thread {
        what: &'static str,
        #[source]
        source: std::io::Error,
    },
    /// The SIGINT/SIGTERM handlers could not be installed.
    #[error("cannot install signal handlers: {0}")]
    Signals(#[source] std::io::Error),
    /// A timer of period zero would fire without end.
    #[error("a timer's period must be positive")]
    ZeroPeriod,
}

impl NodeError {
    /// The exit code of an operator that failed for good ([`NodeError::Permanent`]); `up` never
    /// restarts an operator that exits with it (sysexits' `EX_CONFIG`: the setup must change).
    pub const EXIT_NO_RESTART: u8 = 78;

    /// Wraps an operator crate's own error type.
    pub fn operator(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        NodeError::Operator(Box::new(error))
    }

    /// Wraps an operator's error that restarting cannot mend ([`NodeError::Permanent`]).
    pub fn permanent(error: impl std::error::Error + Send + Sync + 'static) -> Self {
        NodeError::Permanent(Box::new(error))
    }

    /// The process's exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            NodeError::Permanent(_) => Self::EXIT_NO_RESTART,
            _ => 1,
        }
    }
}

impl From<zenoh::Error> for NodeError {
    fn from(error: zenoh::Error) -> Self {
        NodeError::Zenoh(error)
    }
}
