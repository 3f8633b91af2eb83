//! The kinematic quadrotor: body-frame velocity and yaw-rate setpoints, a first-order response
//! towards them, limits, and process noise. Pure (no I/O, no clock): `step` advances by `dt`.

use hitl_schemas::FlightMode;
use nalgebra::{Rotation3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::world::VehicleLimits;

/// Descent speed while landing (m/s).
pub const LANDING_SPEED_M_S: f64 = 0.5;

/// What the vehicle is asked to do this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Body frame: x forward, y left, z up (m/s).
    pub velocity_body: Vector3<f64>,
    /// Counter-clockwise seen from above (rad/s).
    pub yaw_rate: f64,
    pub mode: FlightMode,
}

impl Setpoint {
    pub const HOVER: Setpoint = Setpoint {
        velocity_body: Vector3::new(0.0, 0.0, 0.0),
        yaw_rate: 0.0,
        mode: FlightMode::Hover,
    };
}

#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    pub position: Vector3<f64>,
    pub yaw: f64,
    /// Body-frame velocity.
    pub velocity_body: Vector3<f64>,
    pub yaw_rate: f64,
    pub mode: FlightMode,
    /// Body-frame acceleration over the last step (what an accelerometer feels, minus gravity).
    pub accel_body: Vector3<f64>,
}

impl Vehicle {
    /// Hovering at `position`, facing `yaw`.
    pub fn hovering(position: Vector3<f64>, yaw: f64) -> Vehicle {
        Vehicle {
            position,
            yaw,
            velocity_body: Vector3::zeros(),
            yaw_rate: 0.0,
            mode: FlightMode::Hover,
            accel_body: Vector3::zeros(),
        }
    }

    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::from_axis_angle(&Vector3::z_axis(), self.yaw)
    }

    /// Advances the vehicle by `dt` seconds towards `setpoint`, with velocity noise of
    /// `noise_m_s` standard deviation per √s (a random walk like gusts).
    pub fn step(
        &mut self,
        setpoint: &Setpoint,
        limits: &VehicleLimits,
        dt: f64,
        noise_m_s: f64,
        rng: &mut impl Rng,
    ) {
        // The caller's dt comes from a clock; a NaN or negative one is no time at all.
        let dt = if dt.is_finite() { dt.max(0.0) } else { 0.0 };
        let Some(aim) = self.aim(setpoint, limits) else {
            return;
        };
        let max_velocity = Vector3::from(limits.max_velocity_m_s).map(finite_limit);
        // The vehicle's limits bound everything it does: the landing speed, and a gust too.
        let within = |v: Vector3<f64>| Vector3::from_fn(|k, _| clamp(v[k], max_velocity[k]));
        // First-order lag, exact for a constant setpoint over the step.
        let alpha = 1.0 - (-dt / limits.response_time_s).exp();
        let before = self.velocity_body;
        self.velocity_body += (aim.velocity_body - self.velocity_body) * alpha;
        self.yaw_rate += (aim.yaw_rate - self.yaw_rate) * alpha;
        if noise_m_s > 0.0 {
            if let Ok(normal) = Normal::new(0.0, noise_m_s * dt.sqrt()) {
                let gust = Vector3::new(normal.sample(rng), normal.sample(rng), 0.0);
                self.velocity_body = within(self.velocity_body + gust);
            }
        }
        self.accel_body = (self.velocity_body - before) / dt.max(1e-9);
        self.position += self.rotation() * self.velocity_body * dt;
        self.yaw = wrap_angle(self.yaw + self.yaw_rate * dt);
        self.touch_down(0.0);
    }

    /// What the vehicle flies towards for `setpoint`, within its limits, and its new mode (set
    /// on `self`); `None` when it is landed or killed, which stops it where it is.
    pub(crate) fn aim(&mut self, setpoint: &Setpoint, limits: &VehicleLimits) -> Option<Setpoint> {
        let (target_velocity, target_yaw_rate, mode) = self.target(setpoint);
        self.mode = mode;
        if mode == FlightMode::Landed || mode == FlightMode::Kill {
            self.velocity_body = Vector3::zeros();
            self.yaw_rate = 0.0;
            self.accel_body = Vector3::zeros();
            return None;
        }
        let max_velocity = Vector3::from(limits.max_velocity_m_s).map(finite_limit);
        let max_yaw_rate = finite_limit(limits.max_yaw_rate_deg_s.to_radians());
        Some(Setpoint {
            velocity_body: Vector3::from_fn(|k, _| clamp(target_velocity[k], max_velocity[k])),
            yaw_rate: clamp(target_yaw_rate, max_yaw_rate),
            mode,
        })
    }

    /// At or below `ground_z` the vehicle is on the ground: a landing ends there.
    pub(crate) fn touch_down(&mut self, ground_z: f64) {
        if self.position.z <= ground_z {
            self.position.z = self.position.z.max(0.0);
            if self.mode == FlightMode::Landing {
                self.mode = FlightMode::Landed;
                self.velocity_body = Vector3::zeros();
                self.yaw_rate = 0.0;
            }
        }
    }

    /// The velocity, yaw rate and mode a setpoint asks for (`step` clamps them).
    fn target(&self, setpoint: &Setpoint) -> (Vector3<f64>, f64, FlightMode) {
        match (self.mode, setpoint.mode) {
            // Kill is final until the episode resets the vehicle.
            (FlightMode::Kill, _) | (_, FlightMode::Kill) => {
                (Vector3::zeros(), 0.0, FlightMode::Kill)
            }
            (FlightMode::Landed, FlightMode::TakingOff) => (
                Vector3::new(0.0, 0.0, LANDING_SPEED_M_S),
                0.0,
                FlightMode::TakingOff,
            ),
            (FlightMode::Landed, _) => (Vector3::zeros(), 0.0, FlightMode::Landed),
            (_, FlightMode::Landing | FlightMode::Landed) => (
                Vector3::new(0.0, 0.0, -LANDING_SPEED_M_S),
                0.0,
                FlightMode::Landing,
            ),
            (_, FlightMode::Hover | FlightMode::TakingOff) => {
                (Vector3::zeros(), 0.0, FlightMode::Hover)
            }
            (_, FlightMode::Velocity) => (
                setpoint.velocity_body,
                setpoint.yaw_rate,
                FlightMode::Velocity,
            ),
        }
    }
}

/// `value` within ±`limit`; a NaN means "no motion", never a NaN pose.
fn clamp(value: f64, limit: f64) -> f64 {
    finite(value).clamp(-limit, limit)
}

/// A limit the world file made non-finite or negative clamps to nothing moving (the world is
/// checked on load; this keeps `clamp` from panicking whatever it holds).
pub(crate) fn finite_limit(limit: f64) -> f64 {
    if limit.is_finite() && limit > 0.0 {
        limit
    } else {
        0.0
    }
}

/// A NaN setpoint means "no motion", never a NaN pose.
fn finite(value: f64) -> f64 {
    if value.is_finite() {
        value
    } else {
        0.0
    }
}

pub fn wrap_angle(angle: f64) -> f64 {
    let wrapped = (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU);
    wrapped - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use rand::SeedableRng;

    use super::*;

    fn limits() -> VehicleLimits {
        VehicleLimits {
            radius_m: 0.2,
            max_velocity_m_s: [1.5, 1.5, 1.0],
            max_yaw_rate_deg_s: 90.0,
            response_time_s: 0.25,
        }
    }

    fn velocity(vx: f64, vy: f64, vz: f64, yaw_rate: f64) -> Setpoint {
        Setpoint {
            velocity_body: Vector3::new(vx, vy, vz),
            yaw_rate,
            mode: FlightMode::Velocity,
        }
    }

    fn fly(vehicle: &mut Vehicle, setpoint: Setpoint, seconds: f64) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..(seconds * 200.0) as usize {
            vehicle.step(&setpoint, &limits(), 0.005, 0.0, &mut rng);
        }
    }

    #[test]
    fn reaches_the_setpoint_with_a_first_order_lag() {
        let mut v = Vehicle::hovering(Vector3::new(0.0, 0.0, 1.0), 0.0);
        fly(&mut v, velocity(1.0, 0.0, 0.0, 0.0), 0.25);
        // One time constant: 63 % of the step.
        assert!(
            (v.velocity_body.x - 0.632).abs() < 0.01,
            "{}",
            v.velocity_body.x
        );
        fly(&mut v, velocity(1.0, 0.0, 0.0, 0.0), 2.0);
        assert!((v.velocity_body.x - 1.0).abs() < 1e-3);
    }

    #[test]
    fn body_velocity_turns_with_yaw() {
        let mut v = Vehicle::hovering(Vector3::new(0.0, 0.0, 1.0), std::f64::consts::FRAC_PI_2);
        fly(&mut v, velocity(1.0, 0.0, 0.0, 0.0), 3.0);
        // Facing +y, forward is +y.
        assert!(
            v.position.y > 2.0 && v.position.x.abs() < 1e-6,
            "{:?}",
            v.position
        );
    }

    #[test]
    fn landing_ends_on_the_ground() {
        let mut v = Vehicle::hovering(Vector3::new(0.0, 0.0, 1.0), 0.0);
        let land = Setpoint {
            mode: FlightMode::Landing,
            ..Setpoint::HOVER
        };
        fly(&mut v, land, 4.0);
        assert_eq!(v.mode, FlightMode::Landed);
        assert_eq!(v.position.z, 0.0);
        // A landed vehicle ignores velocity setpoints.
        fly(&mut v, velocity(1.0, 0.0, 0.0, 0.0), 1.0);
        assert_eq!(v.position.x, 0.0);
    }

    #[test]
    fn gusts_and_the_landing_speed_stay_within_the_limits() {
        let slow = VehicleLimits {
            max_velocity_m_s: [0.2, 0.2, 0.3],
            ..limits()
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut v = Vehicle::hovering(Vector3::new(0.0, 0.0, 1.0), 0.0);
        let land = Setpoint {
            mode: FlightMode::Landing,
            ..Setpoint::HOVER
        };
        for _ in 0..200 {
            // Gusts of 10 m/s per √s: far beyond the limits unless clamped.
            v.step(&land, &slow, 0.005, 10.0, &mut rng);
            for k in 0..3 {
                assert!(
                    v.velocity_body[k].abs() <= slow.max_velocity_m_s[k],
                    "{v:?}"
                );
            }
        }
    }

    proptest! {
        #[test]
        fn limits_hold_for_any_setpoint(
            vx in prop::num::f64::ANY, vy in prop::num::f64::ANY,
            vz in prop::num::f64::ANY, yaw in prop::num::f64::ANY,
        ) {
            let mut v = Vehicle::hovering(Vector3::new(0.0, 0.0, 1.0), 0.0);
            fly(&mut v, velocity(vx, vy, vz, yaw), 1.0);
            let l = limits();
            prop_assert!(v.position.iter().all(|c| c.is_finite()));
            for k in 0..3 {
                prop_assert!(v.velocity_body[k].abs() <= l.max_velocity_m_s[k] + 1e-9);
            }
            prop_assert!(v.yaw_rate.abs() <= l.max_yaw_rate_deg_s.to_radians() + 1e-9);
        }
    }
}
