//! The anafi operator's loop: commands, the `estop` verbs and episodes from the flow and the
//! piloting timer, all as events on the operator's thread. Each tick asks the pilot what to
//! send, hands it to Olympe and publishes what comes back: the drone's state while it is
//! connected, and the video frames decoded since the last tick.

use std::time::Instant;

use hitl_schemas::{ControlSource, EpisodeEvent, FlightMode, Image, VehicleCommand, VehicleState};
use hitl_sdk::{
    control::{EstopReply, EstopRequest, RESET_IS_ITS_OWN_VERB},
    keys, now_ns, Events, FreshInput, Node, NodeError, Output, Rejects, Request,
};

use crate::{
    olympe::{images, Olympe, Report, TickReply},
    pilot::{Action, Hold, Phase, Pilot, Refusal, Seen, Settings},
    validate::Config,
    velocity::{Percent, VelocityLoop},
    COMMAND, EPISODE, IMAGE, STATE,
};

enum Event {
    Command(VehicleCommand),
    Estop(Request),
    Reset(Request),
    Episode(EpisodeEvent),
    Tick,
}

pub fn run(node: Node, config: Config) -> Result<(), NodeError> {
    let Config { params, ip, timing } = config;
    tracing::info!(
        "connecting to the Anafi at {ip} (at most {:.1} s)",
        timing.connect_timeout.as_secs_f64()
    );
    let olympe = Olympe::connect(
        &params.python,
        ip,
        params.video,
        &params.drone,
        timing.connect_timeout,
    )
    .map_err(NodeError::operator)?;
    let mut events = node.events::<Event>();
    events.on_if_wired(COMMAND, Event::Command)?;
    events.control(keys::ESTOP, Event::Estop)?;
    events.control(keys::ESTOP_RESET, Event::Reset)?;
    events.on_if_wired(EPISODE, Event::Episode)?;
    events.timer(timing.tick_period, || Event::Tick)?;
    let fresh = if node.has_input(COMMAND.name()) {
        Some(FreshInput::new(
            &node,
            COMMAND.name(),
            timing.command_max_age,
        )?)
    } else {
        None
    };
    let mut driver = Driver {
        name: node.name().to_owned(),
        olympe,
        piloting_time: timing.command_timeout,
        pilot: Pilot::new(Settings {
            allow_takeoff: params.allow_takeoff,
            limits: params.limits,
            command_timeout: timing.command_timeout,
            land_timeout: timing.land_timeout,
            velocity: VelocityLoop {
                gains: params.gains,
                drone: params.drone,
            },
        }),
        state_out: node.output_for(STATE)?,
        image_out: params.video.then(|| node.output_for(IMAGE)).transpose()?,
        fresh,
        rejects: Rejects::default(),
        refused: 0,
        report: Report::default(),
        seen: Seen::default(),
        connected: true,
        pending: None,
        pixels: Vec::new(),
        acted: (0, 0),
        source: ControlSource::None,
        episode_id: 0,
        frames: 0,
        dropped: 0,
    };
    let served = driver.serve(&mut events);
    // Undeclares the inputs and the verbs: nothing more is obeyed.
    drop(events);
    let landed = driver.land_on_stop();
    if let Some(summary) = driver.rejects.summary() {
        tracing::warn!("{summary}");
    }
    if let Some(summary) = driver.fresh.as_ref().and_then(FreshInput::summary) {
        tracing::warn!("{summary}");
    }
    tracing::info!(
        "{} video frames published, {} dropped before publishing",
        driver.frames,
        driver.dropped
    );
    served.and(landed)
}

struct Driver {
    name: String,
    olympe: Olympe,
    piloting_time: std::time::Duration,
    pilot: Pilot,
    state_out: Output<VehicleState>,
    image_out: Option<Output<Image>>,
    fresh: Option<FreshInput>,
    rejects: Rejects,
    /// Commands not acted on for a reason other than absurdity (logged at powers of two).
    refused: u64,
    report: Report,
    seen: Seen,
    /// The drone's link, as Olympe last said.
    connected: bool,
    /// A one-shot action for the next tick.
    pending: Option<Action>,
    pixels: Vec<u8>,
    acted: (u64, u64),
    source: ControlSource,
    episode_id: u64,
    frames: u64,
    dropped: u64,
}

impl Driver {
    fn serve(&mut self, events: &mut Events<Event>) -> Result<(), NodeError> {
        while let Some(event) = events.next() {
            let now = event.received;
            match event.value {
                Event::Command(c) => {
                    let fresh = self
                        .fresh
                        .as_mut()
                        .is_some_and(|f| f.admit(&c.header, event.received_ns));
                    if fresh {
                        self.command(&c, now);
                    }
                }
                Event::Estop(request) => self.estop(request, now)?,
                Event::Reset(request) => self.reset(request),
                Event::Episode(e) => self.episode_id = e.episode_id,
                Event::Tick => self.tick(now)?,
            }
        }
        Ok(())
    }

    fn command(&mut self, c: &VehicleCommand, now: Instant) {
        match self.pilot.command(c, now, &self.seen) {
            Ok(action) => {
                self.acted = (c.header.stamp_ns, now_ns());
                self.source = c.source;
                if action.is_some() {
                    self.pending = action;
                }
            }
            Err(Refusal::NonFinite(field)) => self.rejects.reject(
                COMMAND.name(),
                format_args!(
                    "{field} of command {} from {:?} is not finite",
                    c.header.seq, c.source
                ),
            ),
            Err(refusal) => {
                self.refused = self.refused.saturating_add(1);
                if self.refused.is_power_of_two() {
                    let why = match refusal {
                        Refusal::EStopped => "in e-stop; reset with `hitl-flow estop FLOW --reset`",
                        Refusal::TakeoffNotAllowed => {
                            "allow_takeoff is false: take off with the drone's controller (or \
                             set allow_takeoff: true)"
                        }
                        Refusal::NotAirborne => "the drone is on the ground: take off first",
                        Refusal::NonFinite(_) => "",
                    };
                    tracing::warn!(
                        "not acted on: a {:?} command from {:?}: {why} ({} such so far)",
                        c.mode,
                        c.source,
                        self.refused
                    );
                }
            }
        }
    }

    fn tick(&mut self, now: Instant) -> Result<(), NodeError> {
        let tick = self.pilot.tick(now, &self.seen);
        match tick.hold_changed {
            Some(Hold::Hover) => tracing::warn!("no command: hovering"),
            Some(Hold::Land) => tracing::warn!("no command: landing"),
            Some(Hold::None) => tracing::info!("commands resumed"),
            None => {}
        }
        if tick.landed {
            tracing::info!("landed");
        }
        let action = self.pending.take().or(tick.action);
        let reply = self.exchange(tick.percent, action)?;
        self.publish(reply)
    }

    fn exchange(
        &mut self,
        percent: Percent,
        action: Option<Action>,
    ) -> Result<TickReply, NodeError> {
        if let Some(action) = action {
            tracing::info!("sending {action:?}");
        }
        self.olympe
            .tick(percent, self.piloting_time, action, &mut self.pixels)
            .map_err(NodeError::operator)
    }

    fn publish(&mut self, reply: TickReply) -> Result<(), NodeError> {
        if let Some(report) = reply.state {
            if report.connected != self.connected {
                self.connected = report.connected;
                if report.connected {
                    tracing::info!("the drone's link is back: state resumes");
                } else {
                    tracing::warn!("the drone's link is lost: state stops until it is back");
                }
            }
            self.seen = report.seen();
            self.report = report;
        }
        self.dropped = reply.dropped;
        if let Some(out) = self.image_out.as_mut() {
            for image in images(&reply.frames, &self.pixels) {
                out.send(image)?;
                self.frames += 1;
                if self.frames == 1 {
                    tracing::info!(
                        "video: {}×{}",
                        reply.frames[0].width,
                        reply.frames[0].height
                    );
                }
            }
        }
        if reply.video_ended {
            tracing::warn!("the drone's video ended");
        }
        if self.connected {
            self.state_out.send(self.state())?;
        }
        Ok(())
    }

    fn state(&self) -> VehicleState {
        let airborne = self.seen.flying.airborne();
        let mode = match self.pilot.phase {
            Phase::TakingOff => FlightMode::TakingOff,
            Phase::Landing if airborne => FlightMode::Landing,
            Phase::Flying if self.pilot.hold() == Hold::None => FlightMode::Velocity,
            _ if airborne => FlightMode::Hover,
            _ => FlightMode::Landed,
        };
        let battery = self.report.battery_percent.filter(|b| b.is_finite());
        VehicleState {
            mode,
            velocity_body_m_s: self.seen.velocity_body_m_s.unwrap_or_default(),
            altitude_m: self
                .report
                .altitude_m
                .filter(|a| a.is_finite())
                .unwrap_or(0.0),
            battery_fraction: battery.map_or(0.0, |b| (b / 100.0).clamp(0.0, 1.0) as f32),
            last_command_source: self.source,
            watchdog_active: self.pilot.hold() != Hold::None,
            episode_id: self.episode_id,
            collided: false,
            command_stamp_ns: self.acted.0,
            command_handled_ns: self.acted.1,
            ..VehicleState::default()
        }
    }

    /// `estop`: land in place at once (not at the next tick); every command is refused until
    /// `estop/reset`.
    fn estop(&mut self, request: Request, now: Instant) -> Result<(), NodeError> {
        let (entered, action) = self.pilot.estop(now, &self.seen);
        let sent = self.exchange(Percent::default(), action);
        let altitude_m = self.report.altitude_m.unwrap_or(0.0);
        let mut message = if entered {
            let m = format!("landing from {altitude_m:.2} m; every command is ignored until reset");
            tracing::warn!("e-stop: {m}");
            m
        } else {
            format!("already in e-stop (altitude {altitude_m:.2} m)")
        };
        if EstopRequest::asked_reset(&request.payload()) {
            message = format!("{RESET_IS_ITS_OWN_VERB}; {message}");
        }
        match sent {
            Ok(reply) => {
                self.reply(request, true, message);
                self.publish(reply)
            }
            Err(e) => {
                self.reply(
                    request,
                    false,
                    format!("the landing could not be sent: {e}"),
                );
                Err(e)
            }
        }
    }

    fn reset(&mut self, request: Request) {
        let (ok, message) = if !self.pilot.estopped {
            (true, "not in e-stop: nothing to reset".to_owned())
        } else if !self.pilot.reset(&self.seen) {
            (
                false,
                format!(
                    "refused: still landing from the e-stop ({:.2} m up); reset once it has \
                     landed",
                    self.report.altitude_m.unwrap_or(0.0)
                ),
            )
        } else {
            tracing::info!("e-stop reset: the drone stays landed until a new command");
            (
                true,
                "e-stop reset: the drone stays landed until a new command".to_owned(),
            )
        };
        self.reply(request, ok, message);
    }

    fn reply(&self, request: Request, ok: bool, message: String) {
        request.reply(&EstopReply::vehicle(
            ok,
            &self.name,
            self.pilot.estopped,
            message,
        ));
    }

    /// Stopped with the drone in the air under this driver: a landing, so that it does not
    /// hover until its battery says otherwise.
    fn land_on_stop(&mut self) -> Result<(), NodeError> {
        let flying = matches!(self.pilot.phase, Phase::TakingOff | Phase::Flying);
        if !flying || !self.seen.flying.airborne() {
            return Ok(());
        }
        tracing::warn!(
            "stopping with the drone at {:.2} m: landing",
            self.report.altitude_m.unwrap_or(0.0)
        );
        self.exchange(Percent::default(), Some(Action::Land))
            .map(|_| ())
    }
}
