//! The messages this driver sends, built in one place: the GCS heartbeat, `COMMAND_LONG`s
//! (mode, arm, takeoff, land, terminate, message intervals), parameter reads and the velocity
//! setpoint — `SET_POSITION_TARGET_LOCAL_NED` in `MAV_FRAME_BODY_NED` with type mask 1479
//! (velocity and yaw rate only), FLU converted to FRD.

use hitl_schemas::Velocity;
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavFrame, MavMessage, MavModeFlag, MavState, MavType,
    PositionTargetTypemask, COMMAND_LONG_DATA, HEARTBEAT_DATA, PARAM_REQUEST_READ_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};

use crate::{
    frames::{flu_to_frd, yaw_rate_flu_to_frd},
    modes::{Autopilot, Mode},
};

/// Position, acceleration and yaw ignored: bits 0–2 (x, y, z), 6–8 (ax, ay, az) and 10 (yaw)
/// set, velocity and yaw rate used. 1 + 2 + 4 + 64 + 128 + 256 + 1024 = 1479.
pub const VELOCITY_TYPE_MASK: u16 = 1479;

/// Who the commands go to: the vehicle's system and autopilot component.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    pub system: u8,
    pub component: u8,
}

/// What the pilot asks of the autopilot; [`message`] makes each a MAVLink message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    SetMode(Mode),
    Arm,
    Takeoff {
        altitude_m: f32,
    },
    Land,
    Terminate,
    /// A velocity setpoint, FLU body frame.
    Setpoint(Velocity),
}

/// This driver's own heartbeat, once a second, as a ground station's (autopilots need a GCS
/// heartbeat for their own link-loss failsafe).
pub fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

pub fn message(action: Action, autopilot: Autopilot, target: Target, boot_ms: u32) -> MavMessage {
    match action {
        Action::SetMode(mode) => {
            let (main, sub) = autopilot.set_mode_params(mode);
            let custom = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits();
            command(
                target,
                MavCmd::MAV_CMD_DO_SET_MODE,
                [f32::from(custom), main, sub, 0.0, 0.0, 0.0, 0.0],
            )
        }
        Action::Arm => command(
            target,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        Action::Takeoff { altitude_m } => command(
            target,
            MavCmd::MAV_CMD_NAV_TAKEOFF,
            // Pitch, empty, empty, yaw (NaN: keep the heading), lat, lon (0: here), altitude.
            [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, altitude_m],
        ),
        Action::Land => command(
            target,
            MavCmd::MAV_CMD_NAV_LAND,
            // Abort altitude, precision mode, empty, yaw (NaN: keep), lat, lon (0: here), alt.
            [0.0, 0.0, 0.0, f32::NAN, 0.0, 0.0, 0.0],
        ),
        Action::Terminate => command(
            target,
            MavCmd::MAV_CMD_DO_FLIGHTTERMINATION,
            [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        Action::Setpoint(v) => setpoint(target, v, boot_ms),
    }
}

#[expect(
    deprecated,
    reason = "BODY_NED (8) is the frame both autopilots take body velocities in: ArduPilot \
              relative to the heading, PX4 as BODY_FRD; its successor BODY_FRD (12) is PX4's only"
)]
fn setpoint(target: Target, v: Velocity, boot_ms: u32) -> MavMessage {
    let [vx, vy, vz] = flu_to_frd([v.vx_m_s, v.vy_m_s, v.vz_m_s]);
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms: boot_ms,
        vx: vx as f32,
        vy: vy as f32,
        vz: vz as f32,
        yaw_rate: yaw_rate_flu_to_frd(v.yaw_rate_rad_s) as f32,
        type_mask: PositionTargetTypemask::from_bits_truncate(VELOCITY_TYPE_MASK),
        target_system: target.system,
        target_component: target.component,
        coordinate_frame: MavFrame::MAV_FRAME_BODY_NED,
        ..SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    })
}

/// Asks for `message_id` every `interval_us` (`MAV_CMD_SET_MESSAGE_INTERVAL`).
pub fn message_interval(target: Target, message_id: u32, interval_us: f32) -> MavMessage {
    command(
        target,
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        [message_id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// Reads one parameter by name.
pub fn param_read(target: Target, name: &str) -> MavMessage {
    MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: target.system,
        target_component: target.component,
        param_id: name.into(),
    })
}

fn command(target: Target, command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: target.system,
        target_component: target.component,
        confirmation: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mask_leaves_velocity_and_yaw_rate_only() {
        // Bit 9 is not a field but a flag (accelerations as forces), moot with them ignored.
        let used: Vec<u32> = (0..12)
            .filter(|bit| *bit != 9 && VELOCITY_TYPE_MASK & (1 << bit) == 0)
            .collect();
        // vx, vy, vz (3–5) and yaw rate (11).
        assert_eq!(used, [3, 4, 5, 11]);
    }

    #[test]
    #[expect(deprecated, reason = "the frame the setpoint is sent in")]
    fn a_flu_velocity_goes_out_frd_in_body_ned() {
        let target = Target {
            system: 1,
            component: 1,
        };
        let v = Velocity {
            vx_m_s: 1.0,
            vy_m_s: 0.5,
            vz_m_s: 0.25,
            yaw_rate_rad_s: 0.2,
        };
        let MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) = setpoint(target, v, 7) else {
            panic!("not a setpoint");
        };
        assert_eq!((m.vx, m.vy, m.vz, m.yaw_rate), (1.0, -0.5, -0.25, -0.2));
        assert_eq!(m.type_mask.bits(), 1479);
        assert_eq!(m.coordinate_frame, MavFrame::MAV_FRAME_BODY_NED);
    }
}
