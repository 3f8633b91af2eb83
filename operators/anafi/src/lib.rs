//! `anafi`: a Parrot Anafi through Olympe, Parrot's Python SDK, which runs in a process of its own
//! environment (`scripts/setup --with anafi` makes `.venv-olympe`; Olympe pins protobuf 3.19.4).
//! Olympe has no velocity command, only `piloting()` in percent of the drone's maximum tilt,
//! vertical speed and yaw rate, so a velocity loop here turns the flow's commands (FLU body
//! frame) into those percentages from the drone's own `SpeedChanged`. The safety logic is this
//! crate's, in Rust: fresh commands only, hover then land when commands stop, e-stop lands and
//! holds until reset, `Kill` lands, never a takeoff unless `allow_takeoff`. Out: `state` and,
//! with `video`, `image` (the Y plane of the drone's H.264 stream, mono8). Olympe exposes no raw
//! IMU, so there is no `imu`. Wiring and failure lines: docs/devices/anafi.md.

mod error;
mod frames;
mod olympe;
mod pilot;
mod run;
mod validate;
mod velocity;

use std::path::{Path, PathBuf};

use hitl_schemas::{EpisodeEvent, Image, VehicleCommand, VehicleState};
use hitl_sdk::{In, Node, NodeError, Operator, Optional, Out, ParamsError, PortSpec};
use schemars::JsonSchema;
use serde::Deserialize;

pub use error::AnafiError;
pub use pilot::{Phase, Pilot, Settings};
pub use validate::Config;
pub use velocity::{Percent, VelocityLoop};

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// The interpreter of the environment with Olympe (relative to the dataflow file), as
    /// `scripts/setup --with anafi` makes it: `../.venv-olympe/bin/python`.
    pub python: PathBuf,
    /// The drone's address: 192.168.42.1 on its own Wi-Fi, 10.202.0.1 for Parrot's Sphinx.
    #[serde(default = "default_ip")]
    pub ip: String,
    /// Publish the drone's video (`rtsp://IP/live`, decoded by Olympe's Pdraw) on `image`.
    #[serde(default = "default_true")]
    pub video: bool,
    /// Piloting updates and `state` messages per second.
    #[serde(default = "default_tick_hz")]
    pub tick_hz: f64,
    /// No fresh command for this long: hover (and Olympe stops piloting by itself after it,
    /// should this operator stop answering).
    #[serde(default = "default_command_timeout")]
    pub command_timeout_s: f64,
    /// No fresh command for this long: land.
    #[serde(default = "default_land_timeout")]
    pub land_timeout_s: f64,
    /// A command older than this when it arrives, or one seen already, is not acted on.
    #[serde(default = "default_command_max_age")]
    pub command_max_age_s: f64,
    /// No drone connected within this long of the start: one line, exit 1 (Olympe's own
    /// connect ignores its timeout and tries for about 45 s).
    #[serde(default = "default_connect_timeout")]
    pub connect_timeout_s: f64,
    /// Take off on a `TakingOff` command. False (the default): the refusal is logged; take
    /// off with the drone's controller.
    #[serde(default)]
    pub allow_takeoff: bool,
    /// What a velocity command is clamped to.
    #[serde(default)]
    pub limits: Limits,
    /// What the drone is set to at connection, so that a percentage means what the velocity
    /// loop assumes.
    #[serde(default)]
    pub drone: DroneSettings,
    /// The velocity loop.
    #[serde(default)]
    pub gains: Gains,
}

/// Velocity command limits, FLU body frame.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Horizontal speed, m/s.
    #[serde(default = "default_horizontal")]
    pub horizontal_m_s: f64,
    /// Climb and descent speed, m/s.
    #[serde(default = "default_vertical")]
    pub vertical_m_s: f64,
    /// Yaw rate, rad/s.
    #[serde(default = "default_yaw_rate")]
    pub yaw_rate_rad_s: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            horizontal_m_s: default_horizontal(),
            vertical_m_s: default_vertical(),
            yaw_rate_rad_s: default_yaw_rate(),
        }
    }
}

/// The Anafi's piloting settings: 100 % of `piloting()` is these.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DroneSettings {
    /// `MaxTilt`, degrees (the Anafi takes 1–40).
    #[serde(default = "default_max_tilt")]
    pub max_tilt_deg: f64,
    /// `MaxVerticalSpeed`, m/s (0.1–4).
    #[serde(default = "default_max_vertical_speed")]
    pub max_vertical_speed_m_s: f64,
    /// `MaxRotationSpeed`, degrees per second (3–200).
    #[serde(default = "default_max_rotation_speed")]
    pub max_rotation_speed_deg_s: f64,
}

impl Default for DroneSettings {
    fn default() -> Self {
        DroneSettings {
            max_tilt_deg: default_max_tilt(),
            max_vertical_speed_m_s: default_max_vertical_speed(),
            max_rotation_speed_deg_s: default_max_rotation_speed(),
        }
    }
}

/// The horizontal velocity loop: tilt for `kp_per_s` × the speed error as an acceleration,
/// plus what holds the target speed against the drag (`drag_per_s` × the target).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    #[serde(default = "default_kp")]
    pub kp_per_s: f64,
    #[serde(default = "default_drag")]
    pub drag_per_s: f64,
}

impl Default for Gains {
    fn default() -> Self {
        Gains {
            kp_per_s: default_kp(),
            drag_per_s: default_drag(),
        }
    }
}

fn default_ip() -> String {
    "192.168.42.1".into()
}
fn default_true() -> bool {
    true
}
fn default_tick_hz() -> f64 {
    20.0
}
fn default_command_timeout() -> f64 {
    0.5
}
fn default_land_timeout() -> f64 {
    5.0
}
fn default_command_max_age() -> f64 {
    0.25
}
fn default_connect_timeout() -> f64 {
    15.0
}
fn default_horizontal() -> f64 {
    1.5
}
fn default_vertical() -> f64 {
    0.8
}
fn default_yaw_rate() -> f64 {
    0.8
}
fn default_max_tilt() -> f64 {
    10.0
}
fn default_max_vertical_speed() -> f64 {
    1.0
}
fn default_max_rotation_speed() -> f64 {
    60.0
}
fn default_kp() -> f64 {
    1.5
}
fn default_drag() -> f64 {
    0.4
}

pub struct Anafi;

const COMMAND: In<VehicleCommand, Optional> = In::latest("command").optional();
const EPISODE: In<EpisodeEvent, Optional> = In::every("episode").optional();
const STATE: Out<VehicleState> = Out::new("state");
const IMAGE: Out<Image> = Out::new("image");

impl Operator for Anafi {
    const KIND: &'static str = "anafi";
    const SUMMARY: &'static str =
        "Parrot Anafi through Olympe: velocity commands in; vehicle state and video out";
    type Params = Params;
    type Config = Config;
    /// The vehicle is where a takeover ends: its commands are served at real-time priority.
    const CONTROL_PATH: bool = true;

    fn inputs() -> Vec<PortSpec> {
        vec![COMMAND.spec(), EPISODE.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![STATE.spec(), IMAGE.spec()]
    }

    /// Every rule of the params (`validate`); the interpreter must exist.
    fn configure(params: Params, base: &Path) -> Result<Config, ParamsError> {
        validate::configure(params, base)
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        run::run(node, config)
    }
}
