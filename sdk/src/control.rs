//! The payloads of the control verbs every operator may answer (DESIGN §3), in one place for
//! the operators that answer them and the CLI that asks.

use serde::{Deserialize, Serialize};

/// What `hitl-flow estop` sends to [`crate::keys::ESTOP`]: `{"reset": bool}`. A request with no
/// payload, or none that reads, is an e-stop, never a reset.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct EstopRequest {
    /// Leave the e-stop instead of entering it.
    pub reset: bool,
}

/// What each answering operator replies, as `hitl-flow estop` prints it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EstopReply {
    pub ok: bool,
    pub operator: String,
    /// The answering operator's state after the request (`e_stop`, `normal`, an arbiter state).
    pub state: String,
    pub message: String,
}
