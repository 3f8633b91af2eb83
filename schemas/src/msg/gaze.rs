use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Delivery, Header};

/// What an eye-movement filter made of one gaze sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GazeLabel {
    /// Slow enough for a fixation, but not long enough to count as one (or not yet judged).
    #[default]
    Unclassified,
    /// Part of a fixation: the eye held on one place.
    Fixation,
    /// Faster than the velocity threshold: the eye moving between places.
    Saccade,
    /// No usable sample: a blink, the tracker lost the eye, or the gaze left the image.
    Invalid,
    /// The eye following a moving point (smooth pursuit). Only a script's truth says so: a
    /// velocity-threshold filter labels pursuit a fixation or a saccade by its speed.
    Pursuit,
}

/// One gaze sample as an eye-movement filter labelled it: the raw sample's stamp and position,
/// its label, and which fixation it belongs to. One per raw sample, in order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FilteredGaze {
    pub header: Header,
    /// Normalised image coordinates (0..1, origin top left), as in the raw sample.
    pub x: f32,
    pub y: f32,
    pub valid: bool,
    pub label: GazeLabel,
    /// Fixations are numbered from 1 in order; 0 for a sample outside any fixation.
    pub fixation: u64,
    /// The eye's angular speed at this sample, degrees per second (0 when it cannot be told).
    pub velocity_deg_s: f32,
}
message!(FilteredGaze, Delivery::Stream, 64 << 10);
