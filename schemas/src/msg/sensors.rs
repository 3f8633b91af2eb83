use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Blob, Chain, Delivery, Header};

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ImageEncoding {
    #[default]
    Mono8,
    Rgb8,
    Jpeg,
}

/// A camera frame. `data` is row-major pixels (`mono8`, `rgb8`) or a JPEG file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Image {
    pub header: Header,
    pub width: u32,
    pub height: u32,
    pub encoding: ImageEncoding,
    pub data: Blob,
    /// The frame's way so far: from its exposure (`header.stamp_ns`) to its publication.
    #[serde(default)]
    pub chain: Chain,
}
// 64 Mpx of rgb8 and then some.
message!(chained Image, Delivery::Droppable, 256 << 20);

/// Body-frame IMU sample (FLU axes).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Imu {
    pub header: Header,
    pub accel_m_s2: [f64; 3],
    pub gyro_rad_s: [f64; 3],
}
message!(Imu, Delivery::Stream, 64 << 10);

/// Ground-truth pose (simulation only): `world_from_body` as position and unit quaternion.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Pose {
    pub header: Header,
    pub position_m: [f64; 3],
    /// Quaternion `[w, x, y, z]`.
    pub orientation: [f64; 4],
}
message!(Pose, Delivery::Stream, 64 << 10);

/// Where the operator is looking, in normalised image coordinates (0..1, origin top left).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Gaze {
    pub header: Header,
    pub x: f32,
    pub y: f32,
    pub valid: bool,
    pub confidence: f32,
}
message!(Gaze, Delivery::Stream, 64 << 10);
