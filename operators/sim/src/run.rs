//! The sim's operator loop: physics steps, IMU and state on timers, commands, episodes and the
//! `estop` verb as events, all on the operator's thread; the camera runs on its own
//! (`camera_loop`) so rendering never delays physics. At shutdown an airborne vehicle lands
//! before the operator exits.

use std::{
    sync::Arc,
    time::{Duration, Instant},
};

use hitl_runtime::{
    control::{EstopReply, EstopRequest},
    keys, now_ns, Events, Node, NodeError, Output, Request,
};
use hitl_schemas::{
    EpisodeEvent, EpisodeEventKind, FlightMode, Header, Image, Imu, Pose, VehicleCommand,
    VehicleState,
};
use nalgebra::{UnitQuaternion, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::{
    camera_loop::{self, View},
    collision::collision,
    gate::{Accepted, CommandGate, Control},
    render::Lighting,
    shutter::Shutter,
    spawn, validate,
    vehicle::{Setpoint, Vehicle},
    watchdog::Hold,
    Params, SimError, World,
};

/// Everything the operator's loop waits for, in priority order.
enum Event {
    Command(VehicleCommand),
    Estop(Request),
    Episode(EpisodeEvent),
    Physics,
    Imu,
    State,
}

pub fn run(node: Node, params: Params) -> Result<(), NodeError> {
    // The SDK ran the same check; this is where the durations come from.
    let timing = validate::check(&params)?;
    // Absolute, so an error names the file wherever the flow was started from.
    let world_path = std::fs::canonicalize(&params.world)
        .or_else(|_| std::path::absolute(&params.world))
        .unwrap_or_else(|_| params.world.clone());
    let world = World::load(&world_path).map_err(NodeError::operator)?;

    let mut events = node.events::<Event>();
    // Commands first: a fresh command is served before anything else that is ready.
    if node.has_input("command") {
        events.input("command", Event::Command)?;
    }
    events.control(keys::ESTOP, Event::Estop)?;
    if node.has_input("episode") {
        events.input("episode", Event::Episode)?;
    }
    events.timer(timing.physics_period, || Event::Physics)?;
    events.timer(timing.imu_period, || Event::Imu)?;
    events.timer(timing.state_period, || Event::State)?;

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
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let episode = Episode::begin(&world, &params, 0, &mut rng);
    let view = Arc::new(Shutter::new(episode.view(now_ns())));
    let image_out = node.output::<Image>("image")?;
    let camera = camera_loop::spawn(&node, &params, &world, image_out, Arc::clone(&view))?;
    let now = Instant::now();
    let mut sim = Sim {
        name: node.name().to_owned(),
        gate: CommandGate::new(timing.watchdog, &world.vehicle, now),
        imu_out: node.output::<Imu>("imu")?,
        state_out: node.output::<VehicleState>("state")?,
        pose_out: node.output::<Pose>("pose")?,
        target_out: node.output::<Pose>("target")?,
        obstacle_out: node.output::<Pose>("obstacle")?,
        imu_noise: Normal::new(0.0, 0.05)
            .map_err(|e| NodeError::operator(SimError::ImuNoise(e)))?,
        target_pose,
        world,
        params,
        rng,
        episode,
        view,
        last_step: now,
        stepped_ns: now_ns(),
        last_hold: Hold::None,
    };

    let served = sim.serve(&mut events);
    // Undeclares the inputs and the verb: nothing more is obeyed while the vehicle lands.
    drop(events);
    let landed =
        served.and_then(|()| sim.land_on_stop(timing.stop_land_timeout, timing.state_period));
    node.stop();
    let camera = camera
        .join()
        .map_err(|_| NodeError::operator(SimError::CameraPanicked))
        .and_then(|ended| ended);
    landed.and(camera)
}

/// The vehicle, its world and what it publishes.
struct Sim {
    name: String,
    world: World,
    params: Params,
    rng: ChaCha8Rng,
    episode: Episode,
    gate: CommandGate,
    /// What the camera thread renders from.
    view: Arc<Shutter>,
    imu_out: Output<Imu>,
    state_out: Output<VehicleState>,
    pose_out: Output<Pose>,
    target_out: Output<Pose>,
    obstacle_out: Output<Pose>,
    imu_noise: Normal<f64>,
    target_pose: Pose,
    last_step: Instant,
    /// When the last physics step ran (the stamp of what is published about it).
    stepped_ns: u64,
    last_hold: Hold,
}

impl Sim {
    fn serve(&mut self, events: &mut Events<Event>) -> Result<(), NodeError> {
        while let Some(event) = events.next() {
            match event.value {
                Event::Command(command) => self.command(&command, event.received),
                Event::Estop(request) => self.estop(request),
                Event::Episode(e) => self.episode(&e, event.received),
                Event::Physics => {
                    let now = Instant::now();
                    let setpoint = self.setpoint(now);
                    self.step(&setpoint, now);
                }
                Event::Imu => self.publish_imu()?,
                Event::State => self.publish_state(Instant::now())?,
            }
        }
        Ok(())
    }

    fn command(&mut self, command: &VehicleCommand, received: Instant) {
        match self.gate.command(command, received) {
            Accepted::Yes => {}
            // Rate-limited: the 1st, 2nd, 4th, 8th… of each kind is logged.
            Accepted::NonFinite { count } if count.is_power_of_two() => tracing::warn!(
                "command {} from {:?} has a non-finite component ({:?}): refused, as if it never \
                 came ({count} so far); the watchdog applies",
                command.header.seq,
                command.source,
                command.velocity
            ),
            Accepted::EStopped { count } if count.is_power_of_two() => tracing::warn!(
                "e-stop: ignored a command from {:?} ({count} so far); reset with `hitl-flow \
                 estop FLOW --reset`",
                command.source
            ),
            Accepted::NonFinite { .. } | Accepted::EStopped { .. } => {}
        }
    }

    fn episode(&mut self, event: &EpisodeEvent, received: Instant) {
        match event.kind {
            // A repeated start of the running episode changes nothing.
            EpisodeEventKind::Started
                if event.episode_id == self.episode.id && !self.episode.over => {}
            EpisodeEventKind::Started => {
                self.episode =
                    Episode::begin(&self.world, &self.params, event.episode_id, &mut self.rng);
                self.gate.episode_started(received);
                if self.gate.is_estopped() {
                    tracing::warn!(
                        "episode {}: still in e-stop, the vehicle lands at its start",
                        event.episode_id
                    );
                }
            }
            EpisodeEventKind::Ended | EpisodeEventKind::Discarded => self.episode.over = true,
            EpisodeEventKind::InterventionStarted
            | EpisodeEventKind::InterventionEnded
            | EpisodeEventKind::Saved => {}
        }
    }

    /// Answers `estop`: `{"reset": false}` (or nothing) lands in place and ignores every command
    /// until `{"reset": true}`. An unreadable request is an e-stop, never a reset.
    fn estop(&mut self, request: Request) {
        let (ask, unreadable) = match request.json::<Option<EstopRequest>>() {
            Ok(ask) => (ask.unwrap_or_default(), None),
            Err(e) => (EstopRequest::default(), Some(e)),
        };
        let altitude_m = self.episode.vehicle.position.z;
        let message = if ask.reset {
            if self.gate.reset() {
                tracing::info!(
                    "e-stop reset: the vehicle keeps landing (or stays landed) until a new command"
                );
                "e-stop reset: the vehicle keeps landing, or stays landed, until a new command"
                    .to_owned()
            } else {
                "not in e-stop: nothing to reset".to_owned()
            }
        } else {
            let entered = self.gate.estop();
            // Land in place: stop moving horizontally and turning now, not after the lag.
            let v = &mut self.episode.vehicle;
            v.velocity_body.x = 0.0;
            v.velocity_body.y = 0.0;
            v.yaw_rate = 0.0;
            let why = unreadable
                .map(|e| format!(" (an unreadable request counts as an e-stop: {e})"))
                .unwrap_or_default();
            if entered {
                let message = format!(
                    "landing in place from {altitude_m:.2} m; every command is ignored until \
                     reset{why}"
                );
                tracing::warn!("e-stop: {message}");
                message
            } else {
                format!("already in e-stop (altitude {altitude_m:.2} m){why}")
            }
        };
        request.reply(&EstopReply {
            ok: true,
            operator: self.name.clone(),
            state: if self.gate.is_estopped() {
                "e_stop"
            } else {
                "normal"
            }
            .into(),
            message,
        });
    }

    /// What the vehicle is asked to do at `now`, logging each change of the watchdog.
    fn setpoint(&mut self, now: Instant) -> Setpoint {
        let hold = self.gate.hold(now);
        if hold != self.last_hold && !self.episode.over && !self.gate.is_estopped() {
            match hold {
                Hold::None => tracing::info!("commands resumed"),
                Hold::Hover => tracing::warn!(
                    "no command for {:.1} s: hovering",
                    self.params.command_timeout_s
                ),
                Hold::Land => tracing::warn!(
                    "no command for {:.1} s: landing",
                    self.params.land_timeout_s
                ),
            }
        }
        self.last_hold = hold;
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

    /// One physics step towards `setpoint`, then the camera's view.
    fn step(&mut self, setpoint: &Setpoint, now: Instant) {
        let dt = (now - self.last_step).as_secs_f64().min(0.05);
        self.last_step = now;
        let episode = &mut self.episode;
        episode.vehicle.step(
            setpoint,
            &self.world.vehicle,
            dt,
            self.params.process_noise_m_s,
            &mut self.rng,
        );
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
        self.stepped_ns = now_ns();
        {
            self.view.expose(episode.view(self.stepped_ns));
        }
    }

    fn publish_imu(&mut self) -> Result<(), NodeError> {
        let v = &self.episode.vehicle;
        let noise = &self.imu_noise;
        let rng = &mut self.rng;
        let specific_force = v.accel_body + Vector3::new(0.0, 0.0, 9.81);
        self.imu_out.send(Imu {
            header: stamped(self.stepped_ns),
            accel_m_s2: (specific_force + noise3(noise, rng)).into(),
            gyro_rad_s: [
                noise.sample(rng) * 0.1,
                noise.sample(rng) * 0.1,
                v.yaw_rate + noise.sample(rng) * 0.1,
            ],
        })?;
        Ok(())
    }

    /// Vehicle state, ground-truth pose and the target's pose.
    fn publish_state(&mut self, now: Instant) -> Result<(), NodeError> {
        let stamp_ns = self.stepped_ns;
        let v = &self.episode.vehicle;
        self.state_out.send(VehicleState {
            header: stamped(stamp_ns),
            mode: v.mode,
            velocity_body_m_s: v.velocity_body.into(),
            altitude_m: v.position.z,
            battery_fraction: 1.0,
            last_command_source: self.gate.source(),
            watchdog_active: self.gate.hold(now) != Hold::None,
            episode_id: self.episode.id,
            collided: self.episode.collided,
        })?;
        let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), v.yaw);
        self.pose_out.send(Pose {
            header: stamped(stamp_ns),
            position_m: v.position.into(),
            orientation: [q.w, q.i, q.j, q.k],
        })?;
        self.target_out.send(Pose {
            header: stamped(stamp_ns),
            ..self.target_pose.clone()
        })?;
        if let Some(point) = self.world.nearest_obstacle_point(&v.position) {
            self.obstacle_out.send(Pose {
                header: stamped(stamp_ns),
                position_m: point.into(),
                orientation: [1.0, 0.0, 0.0, 0.0],
            })?;
        }
        Ok(())
    }

    /// Shutdown with the vehicle in the air: land it, stepping physics at `physics_hz` and
    /// publishing state and pose, until it is down or `timeout` has passed.
    fn land_on_stop(&mut self, timeout: Duration, state_period: Duration) -> Result<(), NodeError> {
        let v = &self.episode.vehicle;
        if !airborne(v) {
            return Ok(());
        }
        tracing::info!(
            "stopping with the vehicle at {:.2} m: landing first (at most {:.1} s)",
            v.position.z,
            timeout.as_secs_f64()
        );
        let land = Control::Land.setpoint();
        let mut rate = validate::rate("physics_hz", self.params.physics_hz)?;
        let started = Instant::now();
        let mut next_state = started;
        self.last_step = started;
        loop {
            rate.sleep();
            let now = Instant::now();
            self.step(&land, now);
            let down = !airborne(&self.episode.vehicle);
            if down || now >= next_state {
                next_state += state_period;
                self.publish_state(now)?;
            }
            if down {
                tracing::info!(
                    "landed after {:.1} s; stopping",
                    started.elapsed().as_secs_f64()
                );
                return Ok(());
            }
            if now.saturating_duration_since(started) >= timeout {
                tracing::warn!(
                    "not landed within {:.1} s (altitude {:.2} m); stopping anyway",
                    timeout.as_secs_f64(),
                    self.episode.vehicle.position.z
                );
                return Ok(());
            }
        }
    }
}

/// In the air and able to land (a killed vehicle falls, it does not land).
fn airborne(v: &Vehicle) -> bool {
    !matches!(v.mode, FlightMode::Landed | FlightMode::Kill) && v.position.z > 0.0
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

pub(crate) fn stamped(stamp_ns: u64) -> Header {
    Header { seq: 0, stamp_ns }
}

fn noise3(normal: &Normal<f64>, rng: &mut ChaCha8Rng) -> Vector3<f64> {
    Vector3::new(normal.sample(rng), normal.sample(rng), normal.sample(rng))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_or_partial_estop_request_is_a_stop() {
        let ask: Option<EstopRequest> = serde_json::from_str("null").unwrap();
        assert!(!ask.unwrap_or_default().reset);
        let ask: Option<EstopRequest> = serde_json::from_str("{}").unwrap();
        assert!(!ask.unwrap_or_default().reset);
        let ask: Option<EstopRequest> = serde_json::from_str(r#"{"reset": true}"#).unwrap();
        assert!(ask.unwrap_or_default().reset);
    }
}
