use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Chain, Delivery, Header};

/// Who produced a command (DESIGN §6, invariant 5).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ControlSource {
    #[default]
    None,
    Human,
    Policy,
    Failsafe,
    Estop,
    Script,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum FlightMode {
    #[default]
    Landed,
    TakingOff,
    Hover,
    Velocity,
    Landing,
    Kill,
}

/// Body-frame velocity setpoint (FLU): forward, left, up, and yaw rate (counter-clockwise).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Velocity {
    pub vx_m_s: f64,
    pub vy_m_s: f64,
    pub vz_m_s: f64,
    pub yaw_rate_rad_s: f64,
}

impl Velocity {
    /// Within a driver's limits: the horizontal speed scaled down to `horizontal_m_s` (its
    /// direction kept), the vertical speed and the yaw rate clamped. A limit below 0 or NaN
    /// counts as 0 (`f64::clamp` would panic on it).
    pub fn limited(self, horizontal_m_s: f64, vertical_m_s: f64, yaw_rate_rad_s: f64) -> Velocity {
        let (horizontal_m_s, vertical_m_s, yaw_rate_rad_s) = (
            horizontal_m_s.max(0.0),
            vertical_m_s.max(0.0),
            yaw_rate_rad_s.max(0.0),
        );
        let horizontal = self.vx_m_s.hypot(self.vy_m_s);
        let scale = if horizontal > horizontal_m_s && horizontal > 0.0 {
            horizontal_m_s / horizontal
        } else {
            1.0
        };
        Velocity {
            vx_m_s: self.vx_m_s * scale,
            vy_m_s: self.vy_m_s * scale,
            vz_m_s: self.vz_m_s.clamp(-vertical_m_s, vertical_m_s),
            yaw_rate_rad_s: self.yaw_rate_rad_s.clamp(-yaw_rate_rad_s, yaw_rate_rad_s),
        }
    }
}

/// What the vehicle driver executes.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VehicleCommand {
    pub header: Header,
    pub mode: FlightMode,
    pub velocity: Velocity,
    pub source: ControlSource,
    /// What the command was computed from: the policy action's chain (camera → … → policy)
    /// or the human input's, then the arbiter's hop; only the arbiter's hop for a scripted,
    /// failsafe or e-stop command.
    #[serde(default)]
    pub chain: Chain,
}
message!(chained VehicleCommand, Delivery::Control, 64 << 10);

/// What the vehicle reports about itself.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VehicleState {
    pub header: Header,
    pub mode: FlightMode,
    pub velocity_body_m_s: [f64; 3],
    pub altitude_m: f64,
    pub battery_fraction: f32,
    /// The source of the last command the driver executed.
    pub last_command_source: ControlSource,
    /// True while the driver's own command watchdog holds the vehicle (no fresh command).
    pub watchdog_active: bool,
    /// The episode the vehicle was last reset for (0 before the first reset).
    #[serde(default)]
    pub episode_id: u64,
    /// True once the vehicle touched an obstacle, a wall or the arena's edge this episode.
    #[serde(default)]
    pub collided: bool,
    /// `header.stamp_ns` of the last command the vehicle acted on (0: none yet), and when it
    /// did, ns since the Unix epoch: the end of the human → vehicle latency chain.
    #[serde(default)]
    pub command_stamp_ns: u64,
    #[serde(default)]
    pub command_handled_ns: u64,
}
message!(VehicleState, Delivery::Stream, 64 << 10);
