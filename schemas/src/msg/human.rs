use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Delivery, Header};

/// What the human does with the controller, as a gamepad (or the scripted human) reports it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HumanInput {
    pub header: Header,
    /// Stick axes in -1..1.
    pub axes: Vec<f32>,
    pub buttons: Vec<bool>,
    /// True while the deadman trigger is held.
    pub deadman: bool,
    pub estop: bool,
}
message!(HumanInput, Delivery::Control);
