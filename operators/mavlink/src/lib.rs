//! `mavlink`: a PX4 or ArduPilot vehicle over MAVLink 2 (the ardupilotmega dialect). It turns the
//! flow's velocity commands (FLU body frame) into `SET_POSITION_TARGET_LOCAL_NED` setpoints in
//! `BODY_NED`, takes off and lands with the autopilot's own commands, and publishes the vehicle's
//! `state` and its IMU (`imu`, FLU) from the telemetry it streams. It acts only on fresh commands
//! from the flow; commands that stop make it hover, then land; it never arms unless `allow_arm`.
//! With `commands: false` it only listens: an IMU and state operator for any MAVLink board, or a
//! telemetry log (`file:`). Wiring, frames and failure lines: docs/devices/mavlink.md.

mod control;
mod error;
pub mod frames;
mod link;
pub mod modes;
mod run;
mod telemetry;
mod url;
mod validate;
mod wire;

use std::path::Path;

use hitl_schemas::{EpisodeEvent, Imu, VehicleCommand, VehicleState};
use hitl_sdk::{In, Node, NodeError, Operator, Optional, Out, ParamsError, PortSpec};
use schemars::JsonSchema;
use serde::Deserialize;

pub use error::MavlinkError;
pub use modes::Autopilot;
pub use url::Url;
pub use validate::Config;

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Where the autopilot is: `udpin:HOST:PORT` (listen), `tcpout:HOST:PORT` (connect),
    /// `serial:DEVICE:BAUD`, or `file:PATH` (a telemetry log, read once; relative to the
    /// dataflow file).
    pub url: String,
    /// `auto` (from the vehicle's HEARTBEAT), `px4` or `ardupilot`.
    #[serde(default)]
    pub autopilot: Autopilot,
    /// False: telemetry only (`state`, `imu`); nothing is ever sent that moves the vehicle.
    #[serde(default = "default_true")]
    pub commands: bool,
    /// Velocity setpoints per second while flying (the autopilot's own command-loss failsafe
    /// needs a steady stream).
    #[serde(default = "default_setpoint_hz")]
    pub setpoint_hz: f64,
    /// IMU samples per second asked of the autopilot.
    #[serde(default = "default_imu_hz")]
    pub imu_hz: f64,
    /// No fresh command for this long: hover.
    #[serde(default = "default_command_timeout")]
    pub command_timeout_s: f64,
    /// No fresh command for this long: land (`NAV_LAND`).
    #[serde(default = "default_land_timeout")]
    pub land_timeout_s: f64,
    /// A command older than this when it arrives, or one seen already, is not acted on.
    #[serde(default = "default_command_max_age")]
    pub command_max_age_s: f64,
    /// Takeoff altitude above home, metres.
    #[serde(default = "default_takeoff_alt")]
    pub takeoff_alt_m: f64,
    /// What a velocity command is clamped to.
    #[serde(default)]
    pub limits: Limits,
    /// Arm the vehicle on `TakingOff`. False (the default): a disarmed vehicle stays on the
    /// ground and the refusal is logged; arm it yourself.
    #[serde(default)]
    pub allow_arm: bool,
    /// `Kill` terminates the flight (motors off, the vehicle falls). False (the default):
    /// `Kill` lands.
    #[serde(default)]
    pub allow_terminate: bool,
    /// No HEARTBEAT from a vehicle within this long of the start: one line, exit 1.
    #[serde(default = "default_connect_timeout")]
    pub connect_timeout_s: f64,
    /// No HEARTBEAT for this long once connected: the link is lost, `state` stops.
    #[serde(default = "default_heartbeat_timeout")]
    pub heartbeat_timeout_s: f64,
}

/// Velocity command limits, FLU body frame.
#[derive(Debug, Clone, Copy, Deserialize, JsonSchema)]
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

fn default_true() -> bool {
    true
}
fn default_setpoint_hz() -> f64 {
    20.0
}
fn default_imu_hz() -> f64 {
    50.0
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
fn default_takeoff_alt() -> f64 {
    2.0
}
fn default_horizontal() -> f64 {
    2.0
}
fn default_vertical() -> f64 {
    1.0
}
fn default_yaw_rate() -> f64 {
    1.0
}
fn default_connect_timeout() -> f64 {
    10.0
}
fn default_heartbeat_timeout() -> f64 {
    1.0
}

pub struct Mavlink;

const COMMAND: In<VehicleCommand, Optional> = In::latest("command").optional();
const EPISODE: In<EpisodeEvent, Optional> = In::every("episode").optional();
const STATE: Out<VehicleState> = Out::new("state");
const IMU: Out<Imu> = Out::new("imu");

impl Operator for Mavlink {
    const KIND: &'static str = "mavlink";
    const SUMMARY: &'static str =
        "PX4/ArduPilot over MAVLink 2: velocity commands in; vehicle state and IMU out";
    type Params = Params;
    type Config = Config;
    /// The vehicle is where a takeover ends: its commands are served at real-time priority.
    const CONTROL_PATH: bool = true;

    fn inputs() -> Vec<PortSpec> {
        vec![COMMAND.spec(), EPISODE.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![STATE.spec(), IMU.spec()]
    }

    /// Every rule of the params (`validate`); a `file:` log must exist.
    fn configure(params: Params, base: &Path) -> Result<Config, ParamsError> {
        validate::configure(params, base)
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        run::run(node, config)
    }
}
