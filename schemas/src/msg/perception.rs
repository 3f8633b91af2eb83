use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Chain, Header};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TagDetection {
    pub id: u32,
    pub family: String,
    /// Corners in pixels, counter-clockwise from bottom left as the AprilTag library reports them.
    pub corners_px: [[f64; 2]; 4],
    pub center_px: [f64; 2],
    pub decision_margin: f32,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TagDetections {
    pub header: Header,
    /// `seq` of the image these detections come from.
    pub image_seq: u64,
    pub image_width: u32,
    pub image_height: u32,
    pub detections: Vec<TagDetection>,
}
message!(TagDetections);

/// A feature vector for a policy, with a name per element.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Features {
    pub header: Header,
    /// `seq` of the message the features were computed from.
    pub source_seq: u64,
    pub values: Vec<f32>,
    pub names: Vec<String>,
    /// False when the thing the features describe (the tag) is not visible; `values` are then zeros.
    pub valid: bool,
    /// The way from the camera to these features (`header.stamp_ns` is the camera frame's
    /// stamp).
    #[serde(default)]
    pub chain: Chain,
}
message!(chained Features, crate::Delivery::Stream, 1 << 20);
