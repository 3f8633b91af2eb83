//! The sim's physics loop (commands, episodes, watchdog, IMU, state and pose) on the operator's
//! thread; the camera runs on its own (`camera_loop`) so rendering never delays physics.

use std::{
    sync::{Arc, Mutex},
    time::{Duration, Instant},
};

use hitl_runtime::{now_ns, Node, NodeError, Rate};
use hitl_schemas::{
    ControlSource, EpisodeEventKind, FlightMode, Header, Image, Imu, Pose, VehicleCommand,
    VehicleState,
};
use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::{
    camera_loop::{self, View},
    collision::collision,
    render::Lighting,
    spawn,
    vehicle::{Setpoint, Vehicle},
    watchdog::{Hold, Watchdog},
    Params, World,
};

pub fn run(node: Node, params: Params) -> Result<(), NodeError> {
    check(&params)?;
    // Absolute, so an error names the file wherever the flow was started from.
    let world_path = std::fs::canonicalize(&params.world)
        .or_else(|_| std::path::absolute(&params.world))
        .unwrap_or_else(|_| params.world.clone());
    let world = World::load(&world_path).map_err(|e| NodeError::Failed(e.to_string()))?;
    let watchdog = Watchdog {
        command_timeout: Duration::from_secs_f64(params.command_timeout_s),
        land_timeout: Duration::from_secs_f64(params.land_timeout_s),
    };
    let mut commands = node
        .has_input("command")
        .then(|| node.input::<VehicleCommand>("command"))
        .transpose()?;
    let mut episodes = node
        .has_input("episode")
        .then(|| node.input::<hitl_schemas::EpisodeEvent>("episode"))
        .transpose()?;
    let mut imu_out = node.output::<Imu>("imu")?;
    let mut state_out = node.output::<VehicleState>("state")?;
    let mut pose_out = node.output::<Pose>("pose")?;
    let mut target_out = node.output::<Pose>("target")?;
    let target_pose = {
        let q = UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            world.target.facing_deg.to_radians(),
        );
        Pose {
            header: Header::default(),
            position_m: world.target.position_m,
            orientation: [q.w, q.i, q.j, q.k],
        }
    };
    let image_out = node.output::<Image>("image")?;

    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut episode = Episode::begin(&world, &params, 0, &mut rng);
    let view = Arc::new(Mutex::new(episode.view(now_ns())));
    let camera = camera_loop::spawn(&node, &params, &world, image_out, Arc::clone(&view))?;

    let mut rate = Rate::new(params.physics_hz).ok_or_else(|| bad("physics_hz"))?;
    let imu_period = Duration::from_secs_f64(1.0 / params.imu_hz);
    let state_period = Duration::from_secs_f64(1.0 / params.state_hz);
    let (mut next_imu, mut next_state) = (Instant::now(), Instant::now());
    let mut last_step = Instant::now();
    let mut last_command: Option<VehicleCommand> = None;
    let mut last_command_at = Instant::now();
    let mut last_hold = Hold::None;
    let imu_noise = Normal::new(0.0, 0.05).map_err(|e| NodeError::Failed(e.to_string()))?;

    while node.is_running() {
        rate.sleep();
        let now = Instant::now();
        let dt = (now - last_step).as_secs_f64().min(0.05);
        last_step = now;
        if let Some(events) = episodes.as_mut() {
            while let Some(event) = events.try_recv()? {
                match event.kind {
                    // A repeated start of the running episode changes nothing.
                    EpisodeEventKind::Started
                        if event.episode_id == episode.id && !episode.over => {}
                    EpisodeEventKind::Started => {
                        episode = Episode::begin(&world, &params, event.episode_id, &mut rng);
                        last_command_at = now;
                        last_command = None;
                    }
                    EpisodeEventKind::Ended | EpisodeEventKind::Discarded => episode.over = true,
                    EpisodeEventKind::InterventionStarted
                    | EpisodeEventKind::InterventionEnded
                    | EpisodeEventKind::Saved => {}
                }
            }
        }
        if let Some(input) = commands.as_mut() {
            while let Some(command) = input.try_recv()? {
                last_command = Some(command);
                last_command_at = now;
            }
        }
        let hold = watchdog.hold(now - last_command_at);
        if hold != last_hold && !episode.over {
            match hold {
                Hold::None => tracing::info!("commands resumed"),
                Hold::Hover => {
                    tracing::warn!("no command for {:.1} s: hovering", params.command_timeout_s)
                }
                Hold::Land => {
                    tracing::warn!("no command for {:.1} s: landing", params.land_timeout_s)
                }
            }
        }
        last_hold = hold;
        let setpoint = match (&last_command, hold) {
            // An ended episode, or a crashed vehicle, idles until the next reset (§5.2.3).
            _ if episode.over || episode.collided => Setpoint::HOVER,
            (_, Hold::Land) => Setpoint {
                mode: FlightMode::Landing,
                ..Setpoint::HOVER
            },
            (None, _) | (_, Hold::Hover) => Setpoint::HOVER,
            (Some(command), Hold::None) => setpoint_of(command),
        };
        episode.vehicle.step(
            &setpoint,
            &world.vehicle,
            dt,
            params.process_noise_m_s,
            &mut rng,
        );
        if !episode.collided {
            let landing = matches!(
                episode.vehicle.mode,
                FlightMode::Landing | FlightMode::Landed
            );
            if let Some(what) = collision(&world, &episode.vehicle.position, landing) {
                episode.collided = true;
                episode.vehicle.velocity_body = Vector3::zeros();
                tracing::warn!("episode {}: collided with {what}", episode.id);
            }
        }
        let stamp_ns = now_ns();
        if let Ok(mut shared) = view.lock() {
            *shared = episode.view(stamp_ns);
        }
        if now >= next_imu {
            next_imu += imu_period;
            let v = &episode.vehicle;
            let specific_force = v.accel_body + Vector3::new(0.0, 0.0, 9.81);
            imu_out.send(Imu {
                header: stamped(stamp_ns),
                accel_m_s2: (specific_force + noise3(&imu_noise, &mut rng)).into(),
                gyro_rad_s: [
                    imu_noise.sample(&mut rng) * 0.1,
                    imu_noise.sample(&mut rng) * 0.1,
                    v.yaw_rate + imu_noise.sample(&mut rng) * 0.1,
                ],
            })?;
        }
        if now >= next_state {
            next_state += state_period;
            let v = &episode.vehicle;
            state_out.send(VehicleState {
                header: stamped(stamp_ns),
                mode: v.mode,
                velocity_body_m_s: v.velocity_body.into(),
                altitude_m: v.position.z,
                battery_fraction: 1.0,
                last_command_source: last_command
                    .as_ref()
                    .map_or(ControlSource::None, |c| c.source),
                watchdog_active: hold != Hold::None,
                episode_id: episode.id,
                collided: episode.collided,
            })?;
            let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), v.yaw);
            pose_out.send(Pose {
                header: stamped(stamp_ns),
                position_m: v.position.into(),
                orientation: [q.w, q.i, q.j, q.k],
            })?;
            target_out.send(Pose {
                header: stamped(stamp_ns),
                ..target_pose.clone()
            })?;
        }
    }
    node.stop();
    camera
        .join()
        .map_err(|_| NodeError::Failed("the camera thread panicked".into()))?
}

/// One episode's vehicle and conditions.
struct Episode {
    id: u64,
    vehicle: Vehicle,
    lighting: Lighting,
    collided: bool,
    /// Ended by the task: hold still until the next start.
    over: bool,
}

impl Episode {
    fn begin(world: &World, params: &Params, id: u64, rng: &mut ChaCha8Rng) -> Episode {
        let start = spawn::start(world, params.spawn_set, params.seed, id);
        tracing::info!(
            "episode {id}: start at ({:.2}, {:.2}) m, yaw {:.0}° ({} set)",
            start.position.x,
            start.position.y,
            start.yaw.to_degrees(),
            params.spawn_set.name()
        );
        Episode {
            id,
            vehicle: Vehicle::hovering(start.position, start.yaw),
            lighting: Lighting::random(params.image.light_variation, rng),
            collided: false,
            over: false,
        }
    }

    fn view(&self, stamp_ns: u64) -> View {
        View {
            position: self.vehicle.position,
            yaw: self.vehicle.yaw,
            lighting: self.lighting,
            stamp_ns,
        }
    }
}

fn setpoint_of(command: &VehicleCommand) -> Setpoint {
    let v = &command.velocity;
    Setpoint {
        velocity_body: Vector3::new(v.vx_m_s, v.vy_m_s, v.vz_m_s),
        yaw_rate: v.yaw_rate_rad_s,
        mode: command.mode,
    }
}

pub(crate) fn stamped(stamp_ns: u64) -> Header {
    Header { seq: 0, stamp_ns }
}

fn noise3(normal: &Normal<f64>, rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(normal.sample(rng), normal.sample(rng), normal.sample(rng))
}

pub(crate) fn bad(field: &str) -> NodeError {
    NodeError::Failed(format!("params.{field}: must be a positive number"))
}

fn check(params: &Params) -> Result<(), NodeError> {
    let c = &params.camera;
    let positive = [
        ("physics_hz", params.physics_hz),
        ("imu_hz", params.imu_hz),
        ("state_hz", params.state_hz),
        ("command_timeout_s", params.command_timeout_s),
        ("land_timeout_s", params.land_timeout_s),
        ("camera.rate_hz", c.rate_hz),
        ("camera.fx", c.fx),
        ("camera.fy", c.fy),
        ("camera.width", f64::from(c.width)),
        ("camera.height", f64::from(c.height)),
    ];
    for (field, value) in positive {
        if !(value > 0.0 && value.is_finite()) {
            return Err(bad(field));
        }
    }
    if params.land_timeout_s <= params.command_timeout_s {
        return Err(NodeError::Failed(
            "params.land_timeout_s must be longer than command_timeout_s (hover first, then land)"
                .into(),
        ));
    }
    Ok(())
}
