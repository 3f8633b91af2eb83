//! What the vehicle says about itself, kept from the messages it streams: who it is (the first
//! autopilot HEARTBEAT), its mode and arming, landed state, heading, velocity, altitude and
//! battery; and each IMU sample as an `Imu` in FLU. Pure: the caller passes the time.

use std::time::Instant;

use hitl_schemas::Imu;
use mavlink::{
    dialects::ardupilotmega::{
        MavAutopilot, MavLandedState, MavMessage, MavModeFlag, MavType, HEARTBEAT_DATA,
    },
    MavHeader,
};

use crate::{frames, modes::Autopilot, wire::Target};

/// Standard gravity: SCALED_IMU's accelerations are in milli-g.
const G_M_S2: f64 = 9.806_65;
/// Above this, with no landed state from the autopilot, the vehicle counts as airborne.
const AIRBORNE_M: f64 = 0.3;

#[derive(Debug, Default)]
pub struct Telemetry {
    /// The vehicle, from its first autopilot HEARTBEAT.
    pub target: Option<Target>,
    /// What its HEARTBEAT says it is (`None`: not an autopilot this driver knows).
    pub seen_autopilot: Option<Autopilot>,
    pub heartbeat_at: Option<Instant>,
    /// Between the last two heartbeats.
    pub heartbeat_interval: Option<std::time::Duration>,
    pub custom_mode: u32,
    pub armed: bool,
    pub landed_state: Option<MavLandedState>,
    pub yaw_rad: f64,
    pub velocity_ned_m_s: [f64; 3],
    pub altitude_m: f64,
    pub battery_fraction: f32,
    /// Vehicle messages that were not from the vehicle's system (another vehicle, a camera…).
    pub ignored: u64,
}

/// What one message changed.
#[derive(Debug, PartialEq)]
pub enum Update {
    Nothing,
    /// The first HEARTBEAT of an autopilot: the vehicle is known.
    Found,
    Heartbeat,
    Imu(Imu),
    Param {
        name: String,
        value: f32,
    },
    Ack {
        command: String,
        accepted: bool,
        result: String,
    },
}

impl Telemetry {
    pub fn update(&mut self, header: &MavHeader, message: &MavMessage, now: Instant) -> Update {
        if let MavMessage::HEARTBEAT(h) = message {
            return self.heartbeat(header, h, now);
        }
        match self.target {
            Some(target) if u32::from(target.system) == header.system_id => {}
            _ => {
                self.ignored += 1;
                return Update::Nothing;
            }
        }
        match message {
            MavMessage::ATTITUDE(a) => self.yaw_rad = f64::from(a.yaw),
            MavMessage::LOCAL_POSITION_NED(p) => {
                self.velocity_ned_m_s = [p.vx, p.vy, p.vz].map(f64::from);
                self.altitude_m = -f64::from(p.z);
            }
            MavMessage::EXTENDED_SYS_STATE(s) => self.landed_state = Some(s.landed_state),
            MavMessage::SYS_STATUS(s) if s.battery_remaining >= 0 => {
                self.battery_fraction = f32::from(s.battery_remaining) / 100.0;
            }
            MavMessage::HIGHRES_IMU(i) => {
                return Update::Imu(imu(
                    [i.xacc, i.yacc, i.zacc].map(f64::from),
                    [i.xgyro, i.ygyro, i.zgyro].map(f64::from),
                ))
            }
            MavMessage::SCALED_IMU(i) => {
                return Update::Imu(imu(
                    [i.xacc, i.yacc, i.zacc].map(|a| f64::from(a) * G_M_S2 / 1000.0),
                    [i.xgyro, i.ygyro, i.zgyro].map(|w| f64::from(w) / 1000.0),
                ))
            }
            MavMessage::PARAM_VALUE(p) => {
                return Update::Param {
                    name: p.param_id.to_str().unwrap_or("").to_owned(),
                    value: p.param_value,
                }
            }
            MavMessage::COMMAND_ACK(a) => {
                return Update::Ack {
                    command: format!("{:?}", a.command),
                    accepted: matches!(
                        a.result,
                        mavlink::dialects::ardupilotmega::MavResult::MAV_RESULT_ACCEPTED
                            | mavlink::dialects::ardupilotmega::MavResult::MAV_RESULT_IN_PROGRESS
                    ),
                    result: format!("{:?}", a.result),
                }
            }
            _ => {}
        }
        Update::Nothing
    }

    fn heartbeat(&mut self, header: &MavHeader, h: &HEARTBEAT_DATA, now: Instant) -> Update {
        // Ground stations, cameras and gimbals send heartbeats too: only an autopilot's count.
        if h.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID || h.mavtype == MavType::MAV_TYPE_GCS
        {
            return Update::Nothing;
        }
        let found = match self.target {
            None => {
                // MAVLink 2 system ids are 8 bits; anything else is not a vehicle we can target.
                let Ok(system) = u8::try_from(header.system_id) else {
                    self.ignored += 1;
                    return Update::Nothing;
                };
                self.target = Some(Target {
                    system,
                    component: header.component_id,
                });
                self.seen_autopilot = match h.autopilot {
                    MavAutopilot::MAV_AUTOPILOT_PX4 => Some(Autopilot::Px4),
                    MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA => Some(Autopilot::Ardupilot),
                    _ => None,
                };
                true
            }
            Some(t)
                if u32::from(t.system) == header.system_id
                    && t.component == header.component_id =>
            {
                false
            }
            Some(_) => {
                self.ignored += 1;
                return Update::Nothing;
            }
        };
        if let Some(previous) = self.heartbeat_at {
            self.heartbeat_interval = Some(now.saturating_duration_since(previous));
        }
        self.heartbeat_at = Some(now);
        self.custom_mode = h.custom_mode;
        self.armed = h
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        if found {
            Update::Found
        } else {
            Update::Heartbeat
        }
    }

    /// In the air (by the autopilot's landed state, else by altitude).
    pub fn airborne(&self) -> bool {
        match self.landed_state {
            Some(MavLandedState::MAV_LANDED_STATE_ON_GROUND) => false,
            Some(
                MavLandedState::MAV_LANDED_STATE_IN_AIR
                | MavLandedState::MAV_LANDED_STATE_TAKEOFF
                | MavLandedState::MAV_LANDED_STATE_LANDING,
            ) => true,
            _ => self.armed && self.altitude_m > AIRBORNE_M,
        }
    }

    /// The velocity in FLU body axes.
    pub fn velocity_body_m_s(&self) -> [f64; 3] {
        frames::ned_to_flu_body(self.velocity_ned_m_s, self.yaw_rad)
    }
}

/// An FRD body sample (m/s², rad/s) as the flow's FLU `Imu` (stamped when sent: the autopilot's
/// boot time has no known offset to ours).
fn imu(accel_frd: [f64; 3], gyro_frd: [f64; 3]) -> Imu {
    Imu {
        accel_m_s2: frames::flu_to_frd(accel_frd),
        gyro_rad_s: frames::flu_to_frd(gyro_frd),
        ..Imu::default()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use mavlink::dialects::ardupilotmega::{MavState, HIGHRES_IMU_DATA, SCALED_IMU_DATA};

    use super::*;

    fn header(system_id: u32) -> MavHeader {
        MavHeader {
            system_id,
            component_id: 1,
            sequence: 0,
        }
    }

    fn autopilot_heartbeat(autopilot: MavAutopilot, armed: bool) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 4,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot,
            base_mode: if armed {
                MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
            } else {
                MavModeFlag::empty()
            },
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    #[test]
    fn the_first_autopilot_is_the_vehicle_and_others_are_ignored() {
        let mut t = Telemetry::default();
        let now = Instant::now();
        assert_eq!(
            t.update(&header(255), &crate::wire::heartbeat(), now),
            Update::Nothing
        );
        let hb = autopilot_heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, true);
        assert_eq!(t.update(&header(1), &hb, now), Update::Found);
        assert_eq!(t.seen_autopilot, Some(Autopilot::Ardupilot));
        assert!(t.armed);
        assert_eq!(t.update(&header(1), &hb, now), Update::Heartbeat);
        assert_eq!(t.update(&header(2), &hb, now), Update::Nothing);
        assert_eq!(t.ignored, 1);
    }

    #[test]
    fn a_resting_frd_imu_reads_gravity_up_in_flu() {
        let mut t = Telemetry::default();
        let now = Instant::now();
        let hb = autopilot_heartbeat(MavAutopilot::MAV_AUTOPILOT_PX4, false);
        t.update(&header(1), &hb, now);
        let sample = MavMessage::HIGHRES_IMU(HIGHRES_IMU_DATA {
            zacc: -9.81,
            ygyro: 0.5,
            ..HIGHRES_IMU_DATA::DEFAULT
        });
        let Update::Imu(imu) = t.update(&header(1), &sample, now) else {
            panic!("no imu");
        };
        assert_eq!(imu.accel_m_s2, [0.0, 0.0, f64::from(9.81_f32)]);
        assert_eq!(imu.gyro_rad_s, [0.0, -0.5, 0.0]);
    }

    #[test]
    fn scaled_imu_milli_g_and_milli_rad_are_si_in_flu() {
        let mut t = Telemetry::default();
        let now = Instant::now();
        let hb = autopilot_heartbeat(MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, false);
        t.update(&header(1), &hb, now);
        let sample = MavMessage::SCALED_IMU(SCALED_IMU_DATA {
            xacc: 100,
            zacc: -1000,
            zgyro: 250,
            ..SCALED_IMU_DATA::DEFAULT
        });
        let Update::Imu(imu) = t.update(&header(1), &sample, now) else {
            panic!("no imu");
        };
        let g = 9.806_65;
        assert!((imu.accel_m_s2[0] - 0.1 * g).abs() < 1e-9, "{imu:?}");
        assert!((imu.accel_m_s2[2] - g).abs() < 1e-9, "{imu:?}");
        // 0.25 rad/s clockwise (FRD z) is −0.25 counter-clockwise (FLU z).
        assert!((imu.gyro_rad_s[2] + 0.25).abs() < 1e-9, "{imu:?}");
        // Another system's samples are not this vehicle's.
        assert_eq!(t.update(&header(7), &sample, now), Update::Nothing);
    }
}
