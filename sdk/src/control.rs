//! The payloads of the control verbs every operator may answer (DESIGN §3), in one place for
//! the operators that answer them and the CLI that asks.

use serde::{Deserialize, Serialize};

/// What a request to [`crate::keys::ESTOP`] carries, if anything: nothing is needed, every
/// request stops. A `{"reset": true}` (what `hitl-flow estop --reset` sent before the reset had
/// its own verb, [`crate::keys::ESTOP_RESET`]) stops too; [`EstopRequest::asked_reset`] lets
/// the answer say where the reset went.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct EstopRequest {
    pub reset: bool,
}

impl EstopRequest {
    /// True if the payload asked for a reset on the stop verb (which stops all the same).
    pub fn asked_reset(payload: &[u8]) -> bool {
        serde_json::from_slice::<EstopRequest>(payload).is_ok_and(|r| r.reset)
    }
}

/// What the stop verb answers a request that asked for a reset on it.
pub const RESET_IS_ITS_OWN_VERB: &str =
    "stopped: a reset is its own verb now (`hitl-flow estop FLOW --reset`, key .../estop/reset)";

/// What each answering operator replies, as `hitl-flow estop` prints it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct EstopReply {
    pub ok: bool,
    pub operator: String,
    /// The answering operator's state after the request (`e_stop`, `normal`, an arbiter state).
    pub state: String,
    pub message: String,
}

impl EstopReply {
    /// A vehicle driver's reply: its state is `e_stop` while its latch holds, else `normal`.
    pub fn vehicle(ok: bool, operator: &str, estopped: bool, message: String) -> EstopReply {
        EstopReply {
            ok,
            operator: operator.to_owned(),
            state: if estopped { "e_stop" } else { "normal" }.into(),
            message,
        }
    }
}
