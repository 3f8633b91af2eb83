//! The sim's operator loop: physics steps, camera frames, IMU and state on timers, commands,
//! episodes and the `estop` verb as events, all on the operator's thread; the camera renders on
//! a thread of its own (`camera_loop`) the views this loop hands it, so rendering never delays
//! physics. At shutdown an airborne vehicle lands
//! before the operator exits.
//!
//! In a `clock: sim` flow the sim is the flow's clock: instead of waiting for its timers it
//! moves time on itself, one physics period at a time, and every [`SYNC_STEP`] publishes the time
//! and waits until the whole flow has handled it (`hitl_sdk::flow_time`).

use std::time::{Duration, Instant};

use hitl_pinhole::Camera;
use hitl_schemas::{EpisodeEvent, Features, Imu, Pose, VehicleCommand, VehicleState};
use hitl_sdk::{
    control::{EstopReply, EstopRequest, RESET_IS_ITS_OWN_VERB},
    flow_time::Master,
    keys, now_ns, Event as Arrived, Events, FreshInput, Node, NodeError, Output, Rejects, Request,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{
    camera_loop::{self, Painter, Shutter},
    flight::{stamped, Dynamics, Flight, Settings},
    gate::Accepted,
    pyflyt,
    validate::{self, Config, Timing},
    watchdog::Hold,
    Engine, Params, Scene, SimError, TagView, COMMAND, EPISODE, FEATURES, IMAGE, IMU, OBSTACLE,
    POSE, STATE, TARGET,
};

/// In flow time, how much time passes between two barriers: the arbiter's control period, so
/// each of its ticks sees the vehicle's latest state, and every substep in between is physics.
pub const SYNC_STEP: Duration = Duration::from_millis(20);

/// Everything the operator's loop waits for, in priority order.
enum Event {
    Command(VehicleCommand),
    Estop(Request),
    Reset(Request),
    Episode(EpisodeEvent),
    Physics,
    Frame,
    Imu,
    State,
}

pub fn run(node: Node, config: Config) -> Result<(), NodeError> {
    let Config {
        params,
        timing,
        world,
    } = config;

    let mut events = node.events::<Event>();
    // Commands first: a fresh command is served before anything else that is ready.
    events.on_if_wired(COMMAND, Event::Command)?;
    events.control(keys::ESTOP, Event::Estop)?;
    events.control(keys::ESTOP_RESET, Event::Reset)?;
    events.on_if_wired(EPISODE, Event::Episode)?;
    events.timer(timing.physics_period, || Event::Physics)?;
    events.timer(timing.camera_period, || Event::Frame)?;
    events.timer(timing.imu_period, || Event::Imu)?;
    events.timer(timing.state_period, || Event::State)?;

    let settings = Settings {
        watchdog: timing.watchdog,
        spawn_set: params.spawn_set,
        seed: params.seed,
        light_variation: params.image_params().light_variation,
        process_noise_m_s: params
            .process_noise_m_s
            .unwrap_or(crate::DEFAULT_PROCESS_NOISE_M_S),
        camera: params.camera,
    };
    let (dynamics, painter) = match &params.engine {
        Engine::Builtin => (Dynamics::Kinematic, Painter::Scene(Scene::new(&world))),
        Engine::Pyflyt(engine) => {
            let (physics, camera) = pyflyt::start(engine, &world, &params.camera, params.seed)
                .map_err(|e| NodeError::operator(SimError::Pyflyt(e)))?;
            (Dynamics::Pyflyt(Box::new(physics)), Painter::Pyflyt(camera))
        }
    };
    let mut master = Master::of(&node)?;
    let now = hitl_sdk::now();
    let flight =
        Flight::new(world.clone(), settings, now, dynamics).map_err(NodeError::operator)?;
    let stepped_ns = now_ns();
    // `render: false`: frames are instants for `features` only, and no image is drawn.
    let (shutter, camera) = if params.render {
        let (shutter, camera) = camera_loop::spawn(
            &params,
            &world,
            painter,
            node.output_for(IMAGE)?,
            master.is_some(),
        )?;
        (Some(shutter), Some(camera))
    } else {
        (None, None)
    };
    let fresh = if node.has_input(COMMAND.name()) {
        Some(FreshInput::new(
            &node,
            COMMAND.name(),
            timing.command_max_age,
        )?)
    } else {
        None
    };
    let mut sim = Sim {
        name: node.name().to_owned(),
        flight,
        imu_out: node.output_for(IMU)?,
        state_out: node.output_for(STATE)?,
        pose_out: node.output_for(POSE)?,
        target_out: node.output_for(TARGET)?,
        obstacle_out: node.output_for(OBSTACLE)?,
        features_out: node.output_for(FEATURES)?,
        tag: params.features.map(|f| TagFeatures {
            view: TagView::new(&world, f),
            // Its own stream: the camera's noise and the physics draw theirs apart.
            rng: ChaCha8Rng::seed_from_u64(params.seed.wrapping_add(2)),
            frames: 0,
        }),
        params,
        timing,
        shutter,
        stepped_ns,
        last_hold: Hold::None,
        rejects: Rejects::default(),
        fresh,
        acted: (0, 0),
    };

    let served = match master.as_mut() {
        Some(master) => {
            let served = sim.serve_lockstep(&mut events, master);
            tracing::info!("flow time: {}", master.pace());
            served
        }
        None => sim.serve(&mut events),
    };
    // Undeclares the inputs and the verb: nothing more is obeyed while the vehicle lands.
    drop(events);
    let landed = served.and_then(|()| sim.land_on_stop(master.as_ref()));
    if let Some(summary) = sim.rejects.summary() {
        tracing::warn!("{summary}");
    }
    if let Some(summary) = sim.fresh.as_ref().and_then(FreshInput::summary) {
        tracing::warn!("{summary}");
    }
    let (taken, skipped) = sim
        .shutter
        .as_ref()
        .map_or((0, 0), |s| (s.taken, s.skipped));
    if skipped > 0 {
        tracing::info!(
            "camera: {skipped} of {} frames skipped, rendering took longer than a frame period",
            taken + skipped
        );
    }
    // The shutter goes with the loop's state, and with it the camera thread.
    drop(sim);
    node.stop();
    let camera = camera.map_or(Ok(()), |camera| {
        camera
            .join()
            .map_err(|_| NodeError::operator(SimError::CameraPanicked))
            .and_then(|ended| ended)
    });
    landed.and(camera)
}

/// The tag as the camera model sees it, and what `features` needs besides.
struct TagFeatures {
    view: TagView,
    rng: ChaCha8Rng,
    /// Camera frames so far, rendered or skipped (the `source_seq` of `features`).
    frames: u64,
}

/// The vehicle and what it publishes.
struct Sim {
    name: String,
    flight: Flight,
    params: Params,
    timing: Timing,
    /// Hands the camera thread the view of each frame (`None`: `render: false`).
    shutter: Option<Shutter>,
    imu_out: Output<Imu>,
    state_out: Output<VehicleState>,
    pose_out: Output<Pose>,
    target_out: Output<Pose>,
    obstacle_out: Output<Pose>,
    features_out: Output<Features>,
    /// What `features` are made from (`None`: not asked for).
    tag: Option<TagFeatures>,
    /// When the last physics step ran (the stamp of what is published about it).
    stepped_ns: u64,
    last_hold: Hold,
    /// Commands refused as absurd (a NaN or infinite component).
    rejects: Rejects,
    /// Commands acted on once and only while fresh (`None`: no command input wired).
    fresh: Option<FreshInput>,
    /// The last command acted on: its stamp, and when (ns since the epoch), for the state.
    acted: (u64, u64),
}

impl Sim {
    /// In wall time: each event as it comes, timers included.
    fn serve(&mut self, events: &mut Events<Event>) -> Result<(), NodeError> {
        while let Some(event) = events.next() {
            if !self.handle(event)? {
                break;
            }
        }
        Ok(())
    }

    /// In flow time: everything due now, then time moves on by a physics period, and every
    /// [`SYNC_STEP`] the flow catches up (the frames out, every operator done with them).
    fn serve_lockstep(
        &mut self,
        events: &mut Events<Event>,
        master: &mut Master,
    ) -> Result<(), NodeError> {
        let period = self.timing.physics_period;
        // The first sync is the start: every operator there and waiting.
        let mut since_sync = SYNC_STEP;
        // At a step's boundary (the start, and each sync's rest) the sim takes everything that
        // came; between its substeps only its own timers, so an operator's answer to a
        // substep's output is handled at the next boundary whatever the machine's speed.
        let mut at_boundary = true;
        loop {
            loop {
                let next = match at_boundary {
                    true => events.try_next(),
                    false => events.try_next_timer(),
                };
                let Some(event) = next else { break };
                if !self.handle(event)? {
                    return Ok(());
                }
            }
            at_boundary = false;
            if !events.is_running() {
                return Ok(());
            }
            if since_sync < SYNC_STEP {
                master.advance(period);
                since_sync += period;
                continue;
            }
            if self.shutter.as_mut().is_some_and(|s| !s.developed()) {
                tracing::warn!("the camera has stopped: landing, then stopping the sim");
                return Ok(());
            }
            if !master.sync()? {
                return Ok(());
            }
            since_sync = Duration::ZERO;
            at_boundary = true;
        }
    }

    /// One event; false when the sim must stop (its camera is gone).
    fn handle(&mut self, event: Arrived<Event>) -> Result<bool, NodeError> {
        match event.value {
            Event::Command(command) => {
                let fresh = self
                    .fresh
                    .as_mut()
                    .is_some_and(|f| f.admit(&command.header, event.received_ns));
                // A stale or repeated command is as if it never came: the watchdog ages.
                if fresh {
                    self.command(&command, event.received)?;
                }
            }
            Event::Estop(request) => self.estop(request)?,
            Event::Reset(request) => self.reset(request),
            Event::Episode(e) => self.episode(&e, event.received)?,
            Event::Physics => self.step()?,
            Event::Frame => {
                // The frame's instant is a physics step of its own: the camera renders
                // the vehicle as it is now, not as of the last 200 Hz step.
                self.step()?;
                let view = self.flight.view(self.stepped_ns);
                self.publish_features(&view)?;
                if self.shutter.as_mut().is_some_and(|s| !s.expose(view)) {
                    // Its error comes when it is joined; the vehicle lands first.
                    tracing::warn!("the camera has stopped: landing, then stopping the sim");
                    return Ok(false);
                }
            }
            Event::Imu => {
                self.imu_out.send(self.flight.imu(self.stepped_ns))?;
            }
            Event::State => self.publish_state(hitl_sdk::now())?,
        }
        Ok(true)
    }

    /// The tag's features at this frame's instant, whether or not the camera renders it.
    fn publish_features(&mut self, view: &camera_loop::View) -> Result<(), NodeError> {
        let Some(tag) = &mut self.tag else {
            return Ok(());
        };
        let camera = Camera::posed(&self.params.camera, view.position, view.yaw);
        let header = stamped(view.stamp_ns);
        let features = tag.view.features(&camera, &mut tag.rng, header, tag.frames);
        tag.frames += 1;
        self.features_out.send(features)?;
        Ok(())
    }

    /// Acts on a command. When it changes who controls the vehicle (a takeover, a hand-back),
    /// the state goes out at once: it says which command the vehicle acted on and when, the end
    /// of the human → vehicle latency chain, and the arbiter sees the change without waiting.
    fn command(&mut self, command: &VehicleCommand, received: Instant) -> Result<(), NodeError> {
        let source = self.flight.source();
        match self.flight.command(command, received) {
            Accepted::Yes => {
                self.acted = (command.header.stamp_ns, now_ns());
                if self.flight.source() != source {
                    // With its pose, as always: receivers pair the two by stamp.
                    self.publish_state(hitl_sdk::now())?;
                }
            }
            Accepted::NonFinite { component } => self.rejects.reject(
                COMMAND.name(),
                format_args!(
                    "{component} of command {} from {:?} is not finite (as if it never came: \
                     the watchdog applies)",
                    command.header.seq, command.source
                ),
            ),
            // Not absurd (the arbiter has not heard of the e-stop yet), so not a reject; logged
            // on the 1st, 2nd, 4th… since the e-stop began.
            Accepted::EStopped { count } if count.is_power_of_two() => tracing::warn!(
                "e-stop: ignored a command from {:?} ({count} so far); reset with `hitl-flow \
                 estop FLOW --reset`",
                command.source
            ),
            Accepted::EStopped { .. } => {}
        }
        Ok(())
    }

    fn episode(&mut self, event: &EpisodeEvent, received: Instant) -> Result<(), NodeError> {
        if !self
            .flight
            .episode(event, received)
            .map_err(NodeError::operator)?
        {
            return Ok(());
        }
        // The reset is a step of its own: a fresh stamp. Else the first state of the new episode
        // went out with the last step's stamp, the stamp of the old episode's last frame too,
        // and that frame counted for the new one (a success "after 0.0 s" with the vehicle
        // still at the tag). Frames take their view at their own step, after this one.
        self.stepped();
        if self.flight.is_estopped() {
            tracing::warn!(
                "episode {}: still in e-stop, the vehicle lands at its start",
                event.episode_id
            );
        }
        Ok(())
    }

    /// Answers `estop`: every request lands in place and ignores every command until a reset
    /// ([`keys::ESTOP_RESET`]), whatever it carries.
    fn estop(&mut self, request: Request) -> Result<(), NodeError> {
        let altitude_m = self.flight.altitude_m();
        let entered = match self.flight.estop() {
            Ok(entered) => entered,
            Err(e) => {
                // In e-stop all the same (the gate obeys no command); but the engine is gone,
                // and the sim with it: the requester hears it.
                let message = format!("in e-stop, but the vehicle's engine failed: {e}");
                self.reply_estop(request, false, message);
                return Err(NodeError::operator(e));
            }
        };
        let mut message = if entered {
            let message = format!(
                "landing in place from {altitude_m:.2} m; every command is ignored until reset"
            );
            tracing::warn!("e-stop: {message}");
            message
        } else {
            format!("already in e-stop (altitude {altitude_m:.2} m)")
        };
        if EstopRequest::asked_reset(&request.payload()) {
            message = format!("{RESET_IS_ITS_OWN_VERB}; {message}");
        }
        self.reply_estop(request, true, message);
        Ok(())
    }

    /// Answers `estop/reset`: leaves the e-stop only once the vehicle has landed; it then stays
    /// landed until a command received after the reset.
    fn reset(&mut self, request: Request) {
        let altitude_m = self.flight.altitude_m();
        let (ok, message) = if !self.flight.is_estopped() {
            (true, "not in e-stop: nothing to reset".to_owned())
        } else if self.flight.airborne() {
            (
                false,
                format!(
                    "refused: still landing from the e-stop ({altitude_m:.2} m up); reset once                      it has landed"
                ),
            )
        } else {
            self.flight.reset();
            tracing::info!("e-stop reset: the vehicle stays landed until a new command");
            (
                true,
                "e-stop reset: the vehicle stays landed until a new command".to_owned(),
            )
        };
        self.reply_estop(request, ok, message);
    }

    fn reply_estop(&self, request: Request, ok: bool, message: String) {
        request.reply(&EstopReply::vehicle(
            ok,
            &self.name,
            self.flight.is_estopped(),
            message,
        ));
    }

    /// Logs each change of the watchdog's stage (not while the episode is over or e-stopped,
    /// where holding still is expected).
    fn log_watchdog(&mut self, now: Instant) {
        let hold = self.flight.hold(now);
        if hold != self.last_hold && !self.flight.episode_over() && !self.flight.is_estopped() {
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
    }

    fn step(&mut self) -> Result<(), NodeError> {
        let now = hitl_sdk::now();
        self.log_watchdog(now);
        self.flight.step(now).map_err(NodeError::operator)?;
        self.stepped();
        Ok(())
    }

    /// After a physics step: its stamp.
    fn stepped(&mut self) {
        self.stepped_ns = now_ns();
    }

    /// Vehicle state, ground-truth pose, the target's pose and the nearest obstacle point.
    fn publish_state(&mut self, now: Instant) -> Result<(), NodeError> {
        let stamp_ns = self.stepped_ns;
        self.send_state(now)?;
        self.pose_out.send(self.flight.pose(stamp_ns))?;
        self.target_out.send(self.flight.target(stamp_ns))?;
        if let Some(obstacle) = self.flight.obstacle(stamp_ns) {
            self.obstacle_out.send(obstacle)?;
        }
        Ok(())
    }

    fn send_state(&mut self, now: Instant) -> Result<(), NodeError> {
        let mut state = self.flight.state(self.stepped_ns, now);
        (state.command_stamp_ns, state.command_handled_ns) = self.acted;
        self.state_out.send(state)?;
        Ok(())
    }

    /// Shutdown with the vehicle in the air: land it, stepping physics at `physics_hz` and
    /// publishing state and pose, until it is down or `stop_land_timeout_s` has passed. In flow
    /// time the sim moves the clock on itself (the flow is stopping: no barrier).
    fn land_on_stop(&mut self, master: Option<&Master>) -> Result<(), NodeError> {
        if !self.flight.airborne() {
            return Ok(());
        }
        let timeout = self.timing.stop_land_timeout;
        tracing::info!(
            "stopping with the vehicle at {:.2} m: landing first (at most {:.1} s)",
            self.flight.altitude_m(),
            timeout.as_secs_f64()
        );
        let mut rate = validate::rate("physics_hz", self.params.physics_hz)?;
        let started = hitl_sdk::now();
        let mut next_state = started;
        loop {
            match master {
                Some(master) => master.advance(self.timing.physics_period),
                None => {
                    rate.sleep();
                }
            }
            let now = hitl_sdk::now();
            self.flight.land_step(now).map_err(NodeError::operator)?;
            self.stepped();
            let down = !self.flight.airborne();
            if down || now >= next_state {
                next_state += self.timing.state_period;
                if let Some(master) = master {
                    master.announce()?;
                }
                self.publish_state(now)?;
            }
            if down {
                tracing::info!(
                    "landed after {:.1} s; stopping",
                    now.saturating_duration_since(started).as_secs_f64()
                );
                return Ok(());
            }
            if now.saturating_duration_since(started) >= timeout {
                tracing::warn!(
                    "not landed within {:.1} s (altitude {:.2} m); stopping anyway",
                    timeout.as_secs_f64(),
                    self.flight.altitude_m()
                );
                return Ok(());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_reset_payload_asks_for_a_reset_and_it_stops_all_the_same() {
        for payload in [&b""[..], b"null", b"{}", br#"{"reset": false}"#, b"garbage"] {
            assert!(!EstopRequest::asked_reset(payload), "{payload:?}");
        }
        assert!(EstopRequest::asked_reset(br#"{"reset": true}"#));
    }
}
