use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Chain, Delivery, Header};

/// What the human does with the controller, as a gamepad (or the scripted human) reports it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HumanInput {
    pub header: Header,
    /// Stick axes in -1..1, as fractions of the vehicle's maximum rates, in the order of
    /// [`HumanInput::AXES`]: forward, left, up, yaw (counter-clockwise).
    pub axes: Vec<f32>,
    pub buttons: Vec<bool>,
    /// True while the deadman trigger is held.
    pub deadman: bool,
    pub estop: bool,
    /// From the stick's movement (`header.stamp_ns`) to this message's publication.
    #[serde(default)]
    pub chain: Chain,
}
message!(chained HumanInput, Delivery::Control, 64 << 10);

impl HumanInput {
    /// What each entry of `axes` commands, in order (body frame, FLU).
    pub const AXES: [&'static str; 4] = ["forward", "left", "up", "yaw"];
    pub const FORWARD: usize = 0;
    pub const LEFT: usize = 1;
    pub const UP: usize = 2;
    pub const YAW: usize = 3;
    /// What each entry of `buttons` means, in order.
    pub const BUTTONS: [&'static str; 2] = ["start_episode", "end_episode"];
    pub const START_EPISODE: usize = 0;
    pub const END_EPISODE: usize = 1;

    /// Whether the button at `index` is down (false when the controller does not have it).
    pub fn button(&self, index: usize) -> bool {
        self.buttons.get(index).copied().unwrap_or(false)
    }

    /// The axis at `index`, 0 when the controller does not have it.
    pub fn axis(&self, index: usize) -> f32 {
        self.axes
            .get(index)
            .copied()
            .filter(|a| a.is_finite())
            .unwrap_or(0.0)
    }
}
