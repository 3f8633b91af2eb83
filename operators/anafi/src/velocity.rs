//! The velocity loop: Olympe's `piloting()` takes tilt and rates in percent of the drone's
//! maximums, not velocities, so the flow's FLU velocity (already clamped to the limits) becomes
//! percentages here, from the speed the drone reports (`SpeedChanged`, turned into the body
//! frame). Horizontally a tilt gives an acceleration (g · tan tilt) against the drag: the loop
//! asks for `kp` × the speed error plus what holds the target speed against `drag`. Vertical
//! speed and yaw rate are the drone's own loops: straight percentages of their maximums. Pure.

use hitl_schemas::Velocity;
use serde::Serialize;

use crate::{DroneSettings, Gains};

const G_M_S2: f64 = 9.80665;

/// `piloting()`'s four numbers, each in −100..=100: roll (right +), pitch (forward +), yaw
/// (clockwise seen from above +), gaz (up +).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Percent {
    pub roll: i8,
    pub pitch: i8,
    pub yaw: i8,
    pub gaz: i8,
}

#[derive(Debug, Clone, Copy)]
pub struct VelocityLoop {
    pub gains: Gains,
    pub drone: DroneSettings,
}

impl VelocityLoop {
    /// The percentages for `target` (FLU body, m/s and rad/s) with the drone moving at
    /// `measured` (FLU body, m/s). Without a measured speed the horizontal axes are level (a
    /// hover) rather than flown blind; a value that is not finite counts as 0.
    pub fn percent(&self, target: &Velocity, measured: Option<[f64; 3]>) -> Percent {
        let (pitch, roll) = match measured {
            Some([forward, left, _]) => (
                self.tilt(finite(target.vx_m_s), finite(forward)),
                // Roll is positive to the right; FLU's y is to the left.
                -self.tilt(finite(target.vy_m_s), finite(left)),
            ),
            None => (0.0, 0.0),
        };
        let gaz = 100.0 * finite(target.vz_m_s) / self.drone.max_vertical_speed_m_s;
        // FLU's yaw rate is counter-clockwise; Olympe's yaw is clockwise.
        let yaw = -100.0 * finite(target.yaw_rate_rad_s).to_degrees()
            / self.drone.max_rotation_speed_deg_s;
        Percent {
            roll: percent(roll),
            pitch: percent(pitch),
            yaw: percent(yaw),
            gaz: percent(gaz),
        }
    }

    /// One horizontal axis: the tilt in percent of the maximum for the speed `target` at `now`.
    fn tilt(&self, target: f64, now: f64) -> f64 {
        let accel = self.gains.kp_per_s * (target - now) + self.gains.drag_per_s * target;
        100.0 * (accel / G_M_S2).atan().to_degrees() / self.drone.max_tilt_deg
    }
}

fn finite(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

fn percent(x: f64) -> i8 {
    // NaN (0/0 cannot happen with the checked settings, but) becomes 0 through the clamp's
    // comparison; `as` saturates.
    let clamped = if x.is_nan() {
        0.0
    } else {
        x.clamp(-100.0, 100.0)
    };
    clamped.round() as i8
}

#[cfg(test)]
mod tests {
    use hitl_testkit::hostile_f64;
    use proptest::prelude::*;

    use super::*;

    fn any_value() -> impl Strategy<Value = f64> {
        prop_oneof![6 => -3.0..3.0f64, 10 => hostile_f64()]
    }

    fn velocity_loop() -> VelocityLoop {
        VelocityLoop {
            gains: Gains::default(),
            drone: DroneSettings::default(),
        }
    }

    /// A first-order model of the Anafi's horizontal motion, forward only: a tilt accelerates
    /// (g · tan tilt), drag slows (`drag` × the speed). The loop runs at 20 Hz, the model at 1 kHz.
    fn fly(target: f64, drag: f64, seconds: f64) -> (f64, i8) {
        let l = velocity_loop();
        let (mut v, mut max_pitch) = (0.0_f64, 0_i8);
        let mut pcmd = Percent::default();
        for ms in 0..(seconds * 1000.0) as u32 {
            if ms % 50 == 0 {
                let command = Velocity {
                    vx_m_s: target,
                    ..Velocity::default()
                };
                pcmd = l.percent(&command, Some([v, 0.0, 0.0]));
                max_pitch = max_pitch.max(pcmd.pitch.saturating_abs());
            }
            let tilt = (f64::from(pcmd.pitch) / 100.0 * l.drone.max_tilt_deg).to_radians();
            v += (G_M_S2 * tilt.tan() - drag * v) * 1e-3;
        }
        (v, max_pitch)
    }

    #[test]
    fn on_the_model_it_reaches_the_speed_asked() {
        for target in [0.3, 1.0, 1.5, -1.0] {
            let (v, _) = fly(target, Gains::default().drag_per_s, 4.0);
            assert!(
                (v - target).abs() < 0.05 * target.abs() + 0.02,
                "{target}: {v}"
            );
        }
    }

    #[test]
    fn a_drag_half_again_as_strong_costs_a_tenth_of_the_speed_not_the_loop() {
        let drag = Gains::default().drag_per_s;
        for true_drag in [0.5 * drag, 1.5 * drag] {
            let (v, _) = fly(1.0, true_drag, 6.0);
            assert!((v - 1.0).abs() < 0.15, "drag {true_drag}: {v}");
        }
    }

    #[test]
    fn without_a_measured_speed_it_hovers_level() {
        let command = Velocity {
            vx_m_s: 1.0,
            vy_m_s: 1.0,
            vz_m_s: 0.5,
            yaw_rate_rad_s: 0.5,
        };
        let p = velocity_loop().percent(&command, None);
        assert_eq!((p.roll, p.pitch), (0, 0));
        assert_eq!(p.gaz, 50);
        assert!(p.yaw < 0, "counter-clockwise is Olympe's negative yaw");
    }

    proptest! {
        #![proptest_config(hitl_testkit::proptest_config())]

        #[test]
        fn every_output_is_a_percentage_whatever_comes_in(
            v in proptest::array::uniform4(any_value()),
            m in proptest::array::uniform3(any_value()),
        ) {
            let command = Velocity { vx_m_s: v[0], vy_m_s: v[1], vz_m_s: v[2], yaw_rate_rad_s: v[3] };
            let p = velocity_loop().percent(&command, Some(m));
            for x in [p.roll, p.pitch, p.yaw, p.gaz] {
                prop_assert!((-100..=100).contains(&x));
            }
        }

        #[test]
        fn each_axis_leans_the_way_asked(
            ahead in -1.5..1.5f64, left in -1.5..1.5f64, up in -0.8..0.8f64, ccw in -0.8..0.8f64,
        ) {
            let command = Velocity { vx_m_s: ahead, vy_m_s: left, vz_m_s: up, yaw_rate_rad_s: ccw };
            let p = velocity_loop().percent(&command, Some([0.0; 3]));
            prop_assert!(i32::from(p.pitch) * ahead.signum() as i32 >= 0);
            prop_assert!(i32::from(p.roll) * left.signum() as i32 <= 0);
            prop_assert!(i32::from(p.gaz) * up.signum() as i32 >= 0);
            prop_assert!(i32::from(p.yaw) * ccw.signum() as i32 <= 0);
        }
    }
}
