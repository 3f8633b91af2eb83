//! The vehicle side of the sim, without I/O: what commands, the e-stop and episode events do to
//! the vehicle, the physics step, and every message the sim publishes about it. The caller
//! passes the time, so what holds here holds whatever arrives and whenever — the property tests
//! in `flight/props.rs` feed it anything.

use std::time::Instant;

use hitl_schemas::{
    ControlSource, EpisodeEvent, EpisodeEventKind, FlightMode, Header, Imu, Pose, VehicleCommand,
    VehicleState,
};
use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::{
    camera_loop::View,
    collision::collision,
    gate::{Accepted, CommandGate, Control},
    gusts::Wind,
    pyflyt::{Physics, PyflytError},
    render::Lighting,
    spawn::{self, SpawnSet},
    vehicle::{Setpoint, Vehicle},
    watchdog::{Hold, Watchdog},
    SimError, World,
};

#[cfg(test)]
mod props;

/// A physics step never covers more than this (s), however long the loop stalled: a stall is
/// a pause, not a jump across the room.
const MAX_STEP_S: f64 = 0.05;
/// The IMU's noise, standard deviation (m/s², and a tenth of it in rad/s for the gyro).
const IMU_NOISE: f64 = 0.05;

/// What the vehicle side takes from the params.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Settings {
    pub watchdog: Watchdog,
    pub spawn_set: SpawnSet,
    pub seed: u64,
    pub light_variation: f64,
    pub process_noise_m_s: f64,
    /// The camera a world with `spawn.tag_in_view` starts with the tag in view of.
    pub camera: hitl_pinhole::CameraParams,
}

pub(crate) struct Flight {
    world: World,
    settings: Settings,
    /// One stream for lighting, gusts and IMU noise, so a seed replays a whole run.
    rng: ChaCha8Rng,
    episode: Episode,
    gate: CommandGate,
    imu_noise: Normal<f64>,
    last_step: Instant,
    dynamics: Dynamics,
}

/// What moves the vehicle between steps.
pub(crate) enum Dynamics {
    /// The sim's own first-order quadrotor ([`Vehicle::step`]).
    Kinematic,
    /// PyFlyt's, in its own process ([`crate::pyflyt`]).
    Pyflyt(Box<Physics>),
}

impl Dynamics {
    /// The vehicle at a new start: the engine's too.
    fn reset(&mut self, vehicle: &mut Vehicle) -> Result<(), PyflytError> {
        match self {
            Dynamics::Kinematic => Ok(()),
            Dynamics::Pyflyt(physics) => physics.reset(vehicle),
        }
    }
}

/// One episode's vehicle and conditions.
struct Episode {
    id: u64,
    vehicle: Vehicle,
    lighting: Lighting,
    /// The world's gusts for this episode; `None` in still air.
    wind: Option<Wind>,
    collided: bool,
    /// Ended by the task: hold still until the next start.
    over: bool,
}

impl Flight {
    /// Episode 0 begun at `now`, the vehicle hovering at its start.
    pub fn new(
        world: World,
        settings: Settings,
        now: Instant,
        mut dynamics: Dynamics,
    ) -> Result<Flight, SimError> {
        let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
        let mut episode = Episode::begin(&world, &settings, 0, &mut rng);
        dynamics.reset(&mut episode.vehicle)?;
        Ok(Flight {
            dynamics,
            gate: CommandGate::new(settings.watchdog, &world.vehicle, now),
            imu_noise: Normal::new(0.0, IMU_NOISE).map_err(SimError::ImuNoise)?,
            world,
            settings,
            rng,
            episode,
            last_step: now,
        })
    }

    /// Offers a command received at `now` (see [`CommandGate::command`]).
    pub fn command(&mut self, command: &VehicleCommand, now: Instant) -> Accepted {
        self.gate.command(command, now)
    }

    /// Enters the e-stop, false if already in it. Either way the vehicle stops moving
    /// horizontally and turning now, not after the response lag, and lands in place.
    pub fn estop(&mut self) -> Result<bool, SimError> {
        let entered = self.gate.estop();
        let v = &mut self.episode.vehicle;
        v.velocity_body.x = 0.0;
        v.velocity_body.y = 0.0;
        v.yaw_rate = 0.0;
        if let Dynamics::Pyflyt(physics) = &mut self.dynamics {
            physics.halt(v)?;
        }
        Ok(entered)
    }

    /// Leaves the e-stop; false if it was not in one.
    pub fn reset(&mut self) -> bool {
        self.gate.reset()
    }

    pub fn is_estopped(&self) -> bool {
        self.gate.is_estopped()
    }

    /// Who the last command came from (`Estop` while e-stopped).
    pub fn source(&self) -> ControlSource {
        self.gate.source()
    }

    /// An episode event received at `now`; true when it began a new episode.
    pub fn episode(&mut self, event: &EpisodeEvent, now: Instant) -> Result<bool, SimError> {
        Ok(match event.kind {
            // A repeated start of the running episode changes nothing.
            EpisodeEventKind::Started
                if event.episode_id == self.episode.id && !self.episode.over =>
            {
                false
            }
            EpisodeEventKind::Started => {
                self.episode =
                    Episode::begin(&self.world, &self.settings, event.episode_id, &mut self.rng);
                self.dynamics.reset(&mut self.episode.vehicle)?;
                self.gate.episode_started(now);
                true
            }
            // Only the running episode's end stops it: an end for another id (a late event of
            // the one before, or any peer's) would freeze an episode still being flown.
            EpisodeEventKind::Ended | EpisodeEventKind::Discarded
                if event.episode_id == self.episode.id =>
            {
                self.episode.over = true;
                false
            }
            EpisodeEventKind::Ended | EpisodeEventKind::Discarded => false,
            EpisodeEventKind::InterventionStarted
            | EpisodeEventKind::InterventionEnded
            | EpisodeEventKind::Saved => false,
        })
    }

    /// Ended by the task, and not yet restarted.
    pub fn episode_over(&self) -> bool {
        self.episode.over
    }

    /// The watchdog's stage at `now`.
    pub fn hold(&self, now: Instant) -> Hold {
        self.gate.hold(now)
    }

    /// One physics step at `now`, towards what the commands, the watchdog and the e-stop ask.
    pub fn step(&mut self, now: Instant) -> Result<(), SimError> {
        let setpoint = self.setpoint(now);
        self.advance(&setpoint, now)
    }

    /// One physics step at `now`, landing whatever was commanded (the operator is stopping).
    pub fn land_step(&mut self, now: Instant) -> Result<(), SimError> {
        self.advance(&Control::Land.setpoint(), now)
    }

    /// In the air and able to land (a killed vehicle falls, it does not land).
    pub fn airborne(&self) -> bool {
        let v = &self.episode.vehicle;
        !matches!(v.mode, FlightMode::Landed | FlightMode::Kill) && v.position.z > 0.0
    }

    pub fn altitude_m(&self) -> f64 {
        self.episode.vehicle.position.z
    }

    fn setpoint(&self, now: Instant) -> Setpoint {
        match self.gate.control(now) {
            // An ended episode, or a crashed vehicle, does not move on until the next reset
            // (§5.2.3) — but it still hovers, lands or takes off as the arbiter says.
            Control::Execute(setpoint) if self.episode.over || self.episode.collided => Setpoint {
                mode: match setpoint.mode {
                    FlightMode::Velocity => FlightMode::Hover,
                    mode => mode,
                },
                ..Setpoint::HOVER
            },
            control => control.setpoint(),
        }
    }

    fn advance(&mut self, setpoint: &Setpoint, now: Instant) -> Result<(), SimError> {
        // A clock read before the last step's is no time at all.
        let dt = now
            .saturating_duration_since(self.last_step)
            .as_secs_f64()
            .min(MAX_STEP_S);
        self.last_step = now;
        let episode = &mut self.episode;
        match &mut self.dynamics {
            Dynamics::Kinematic => episode.vehicle.step(
                setpoint,
                &self.world.vehicle,
                dt,
                self.settings.process_noise_m_s,
                &mut self.rng,
            ),
            Dynamics::Pyflyt(physics) => {
                physics.step(&mut episode.vehicle, setpoint, &self.world.vehicle, dt)?
            }
        }
        if let Some(wind) = &mut episode.wind {
            let blowing = wind.advance(dt);
            // Wind moves a vehicle in the air that is still flying its episode: not one on the
            // ground, crashed, landing, or done.
            let flying = matches!(
                episode.vehicle.mode,
                FlightMode::Hover | FlightMode::Velocity
            );
            if flying && !episode.collided && !episode.over {
                episode.vehicle.position += blowing * dt;
            }
        }
        if !episode.collided {
            let landing = matches!(
                episode.vehicle.mode,
                FlightMode::Landing | FlightMode::Landed
            );
            if let Some(what) = collision(&self.world, &episode.vehicle.position, landing) {
                episode.collided = true;
                episode.vehicle.velocity_body = Vector3::zeros();
                tracing::warn!("episode {}: collided with {what}", episode.id);
            }
        }
        Ok(())
    }

    /// What the camera renders from, as of the last step (stamped `stamp_ns`).
    pub fn view(&self, stamp_ns: u64) -> View {
        View {
            position: self.episode.vehicle.position,
            yaw: self.episode.vehicle.yaw,
            lighting: self.episode.lighting,
            stamp_ns,
        }
    }

    pub fn state(&self, stamp_ns: u64, now: Instant) -> VehicleState {
        let v = &self.episode.vehicle;
        VehicleState {
            header: stamped(stamp_ns),
            mode: v.mode,
            velocity_body_m_s: v.velocity_body.into(),
            altitude_m: v.position.z,
            battery_fraction: 1.0,
            last_command_source: self.gate.source(),
            watchdog_active: self.gate.hold(now) != Hold::None,
            episode_id: self.episode.id,
            collided: self.episode.collided,
            // The shell knows which command it acted on, and when.
            command_stamp_ns: 0,
            command_handled_ns: 0,
        }
    }

    /// Ground truth: where the vehicle is and faces.
    pub fn pose(&self, stamp_ns: u64) -> Pose {
        let v = &self.episode.vehicle;
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), v.yaw);
        Pose {
            header: stamped(stamp_ns),
            position_m: v.position.into(),
            orientation: [q.w, q.i, q.j, q.k],
        }
    }

    /// Ground truth: where the tag is and faces.
    pub fn target(&self, stamp_ns: u64) -> Pose {
        let t = &self.world.target;
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), t.facing_deg.to_radians());
        Pose {
            header: stamped(stamp_ns),
            position_m: t.position_m,
            orientation: [q.w, q.i, q.j, q.k],
        }
    }

    /// Ground truth: the nearest point of the nearest obstacle, if the world has any.
    pub fn obstacle(&self, stamp_ns: u64) -> Option<Pose> {
        let point = self
            .world
            .nearest_obstacle_point(&self.episode.vehicle.position)?;
        Some(Pose {
            header: stamped(stamp_ns),
            position_m: point.into(),
            orientation: [1.0, 0.0, 0.0, 0.0],
        })
    }

    /// What an IMU on the vehicle reads after the last step, with its noise.
    pub fn imu(&mut self, stamp_ns: u64) -> Imu {
        let v = &self.episode.vehicle;
        let (noise, rng) = (&self.imu_noise, &mut self.rng);
        let specific_force = v.accel_body + Vector3::new(0.0, 0.0, 9.81);
        let mut sample = || noise.sample(rng);
        Imu {
            header: stamped(stamp_ns),
            accel_m_s2: [
                specific_force.x + sample(),
                specific_force.y + sample(),
                specific_force.z + sample(),
            ],
            gyro_rad_s: [sample() * 0.1, sample() * 0.1, v.yaw_rate + sample() * 0.1],
        }
    }
}

impl Episode {
    fn begin(world: &World, settings: &Settings, id: u64, rng: &mut ChaCha8Rng) -> Episode {
        let start = spawn::start(
            world,
            &settings.camera,
            settings.spawn_set,
            settings.seed,
            id,
        );
        tracing::info!(
            "episode {id}: start at ({:.2}, {:.2}) m, yaw {:.0}° ({} set)",
            start.position.x,
            start.position.y,
            start.yaw.to_degrees(),
            settings.spawn_set.name()
        );
        Episode {
            id,
            vehicle: Vehicle::hovering(start.position, start.yaw),
            lighting: Lighting::random(settings.light_variation, rng),
            wind: world
                .gusts
                .as_ref()
                .map(|g| Wind::new(g, settings.seed, id)),
            collided: false,
            over: false,
        }
    }
}

pub(crate) fn stamped(stamp_ns: u64) -> Header {
    Header {
        seq: 0,
        stamp_ns,
        ..Default::default()
    }
}
