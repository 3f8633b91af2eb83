//! The vehicle's dynamics in PyFlyt: the sim's setpoint (already through its gate, watchdog and
//! limits) goes to PyFlyt's QuadX as flight mode 5 (body u, v, yaw rate, vertical velocity), in
//! whole control periods of PyFlyt's own, and the pose and velocities come back. The time asked
//! for is the time that passed: what a period does not cover waits for the next step.

use std::{path::Path, time::Duration};

use hitl_schemas::FlightMode;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use serde_json::json;

use hitl_sdk::worker::{Scripts, Worker};

use super::{
    process::{spec, START_DEADLINE},
    PyflytError,
};
use crate::{
    vehicle::{Setpoint, Vehicle},
    world::{VehicleLimits, World},
};

/// The most control periods one request steps; the engine refuses more (physics.py, MAX_STEPS).
/// The sim steps at most 50 ms at once, six periods.
const MAX_STEPS: f64 = 120.0;
/// A step of a few periods takes a millisecond or two: an engine silent this long is stuck.
const STEP_DEADLINE: Duration = Duration::from_secs(2);
/// A landing ends when the vehicle touches something and no longer descends faster than this
/// (m/s): on the floor, or on top of a box.
const LANDED_BELOW_M_S: f64 = 0.05;

pub(crate) struct Physics {
    worker: Worker,
    step_s: f64,
    /// Time passed that no whole PyFlyt period has covered yet.
    owed_s: f64,
}

#[derive(Debug, Deserialize)]
struct State {
    position_m: [f64; 3],
    yaw_rad: f64,
    /// In the sim's body frame: turning with the yaw only.
    velocity_m_s: [f64; 3],
    accel_m_s2: [f64; 3],
    yaw_rate_rad_s: f64,
    /// Touching anything (the floor, a wall, a box).
    contact: bool,
}

#[derive(Serialize)]
struct Step {
    op: &'static str,
    n: u64,
    setpoint: [f64; 4],
    armed: bool,
}

impl Physics {
    /// Starts the physics process with the world's boxes; [`Physics::ready`] waits for it.
    pub(crate) fn start(
        python: &Path,
        scripts: &Scripts,
        world: &World,
        seed: u64,
    ) -> Result<Physics, PyflytError> {
        let init = json!({
            "op": "init",
            "world": world_json(world),
            // PyFlyt's motor noise is drawn from it; in [1, 2³¹ − 1), as numpy takes it.
            "seed": seed % ((1 << 31) - 1) + 1,
            "max_vz_m_s": world.vehicle.max_velocity_m_s[2],
            "start": { "position_m": [0.0, 0.0, 1.0], "yaw_rad": 0.0 },
        });
        Ok(Physics {
            worker: Worker::start(spec(python, scripts, "physics"), &init, 0)?,
            step_s: 0.0,
            owed_s: 0.0,
        })
    }

    /// Its answer to `init`: the PyFlyt version and its control period, logged.
    pub(crate) fn ready(&mut self) -> Result<(), PyflytError> {
        let reply = self.worker.ready(START_DEADLINE)?;
        let step_s = reply.get("step_s").and_then(serde_json::Value::as_f64);
        match step_s.filter(|s| s.is_finite() && *s > 0.0) {
            Some(s) => self.step_s = s,
            None => {
                return Err(self
                    .worker
                    .protocol(format!("no positive step_s in {reply}")))
            }
        }
        tracing::info!(
            "engine: PyFlyt {} QuadX, control period {:.1} ms (flight mode 5: body u, v, yaw \
             rate, vz)",
            reply
                .get("pyflyt")
                .and_then(serde_json::Value::as_str)
                .unwrap_or("?"),
            self.step_s * 1e3
        );
        Ok(())
    }

    /// The vehicle hovering at its start again: PyFlyt's too.
    pub(crate) fn reset(&mut self, vehicle: &mut Vehicle) -> Result<(), PyflytError> {
        let position: [f64; 3] = vehicle.position.into();
        let state: State = self.worker.ask(
            &json!({ "op": "reset", "position_m": position, "yaw_rad": vehicle.yaw }),
            STEP_DEADLINE,
        )?;
        self.owed_s = 0.0;
        take(vehicle, &state);
        Ok(())
    }

    /// The e-stop: PyFlyt's vehicle stops moving horizontally and turning now, as the builtin's.
    pub(crate) fn halt(&mut self, vehicle: &mut Vehicle) -> Result<(), PyflytError> {
        let state: State = self.worker.ask(&json!({ "op": "halt" }), STEP_DEADLINE)?;
        take(vehicle, &state);
        Ok(())
    }

    /// `dt` seconds towards `setpoint`, in whole PyFlyt periods.
    pub(crate) fn step(
        &mut self,
        vehicle: &mut Vehicle,
        setpoint: &Setpoint,
        limits: &VehicleLimits,
        dt: f64,
    ) -> Result<(), PyflytError> {
        let dt = if dt.is_finite() { dt.max(0.0) } else { 0.0 };
        let aim = vehicle.aim(setpoint, limits);
        self.owed_s += dt;
        let n = (self.owed_s / self.step_s).floor().min(MAX_STEPS);
        if n < 1.0 {
            return Ok(());
        }
        self.owed_s = (self.owed_s - n * self.step_s).max(0.0);
        // Landed or killed: the motors stop (a killed vehicle falls, a landed one rests).
        let (armed, setpoint) = match aim {
            Some(aim) => (
                true,
                [
                    aim.velocity_body.x,
                    aim.velocity_body.y,
                    aim.yaw_rate,
                    aim.velocity_body.z,
                ],
            ),
            None => (false, [0.0; 4]),
        };
        let state: State = self.worker.ask(
            &Step {
                op: "step",
                n: n as u64,
                setpoint,
                armed,
            },
            STEP_DEADLINE,
        )?;
        take(vehicle, &state);
        match vehicle.mode {
            FlightMode::Landed => {
                vehicle.velocity_body = Vector3::zeros();
                vehicle.yaw_rate = 0.0;
            }
            FlightMode::Landing if state.contact && state.velocity_m_s[2] > -LANDED_BELOW_M_S => {
                vehicle.mode = FlightMode::Landed;
                vehicle.velocity_body = Vector3::zeros();
                vehicle.yaw_rate = 0.0;
            }
            _ => {}
        }
        Ok(())
    }
}

/// PyFlyt's state into the sim's vehicle. The engine sends finite numbers only (a NaN is an
/// error there, never a value), and serde refuses anything else.
fn take(vehicle: &mut Vehicle, state: &State) {
    vehicle.position = Vector3::from(state.position_m);
    vehicle.yaw = crate::vehicle::wrap_angle(state.yaw_rad);
    vehicle.velocity_body = Vector3::from(state.velocity_m_s);
    vehicle.yaw_rate = state.yaw_rate_rad_s;
    vehicle.accel_body = Vector3::from(state.accel_m_s2);
}

/// The world as the engine's scene builds it: the arena, the obstacle boxes, and the wall the
/// tag hangs on.
pub(crate) fn world_json(world: &World) -> serde_json::Value {
    let centre: [f64; 3] = world.tag_center().into();
    let normal: [f64; 3] = world.tag_normal().into();
    json!({
        "arena": { "x_m": world.arena.x_m, "y_m": world.arena.y_m, "z_m": world.arena.z_m },
        "obstacles": world.obstacles.iter()
            .map(|o| json!({ "min_m": o.min_m, "max_m": o.max_m }))
            .collect::<Vec<_>>(),
        "tag_wall": { "point_m": centre, "normal": normal },
    })
}
