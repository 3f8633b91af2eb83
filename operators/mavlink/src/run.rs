//! The mavlink operator's loop: commands, the `estop` verbs and episodes from the flow, the
//! link's messages, the setpoint timer and this driver's own heartbeat, all as events on the
//! operator's thread. The vehicle's state goes out on each setpoint tick while its heartbeat is
//! fresh, and its IMU with each sample. The vehicle found: `found`; the e-stop verbs and landing
//! when stopped: `verbs`.

use std::time::{Duration, Instant};

use hitl_schemas::{ControlSource, EpisodeEvent, FlightMode, Imu, VehicleCommand, VehicleState};
use hitl_sdk::{
    keys, now_ns, Events, FreshInput, Node, NodeError, Output, Rejects, Request,
    DEFAULT_CONSUMER_WAIT,
};
use mavlink::{dialects::ardupilotmega::MavMessage, MavHeader};

use crate::{
    control::{Hold, Note, Phase, Pilot, Refusal, Settings},
    link::{Link, LinkEvent},
    telemetry::{Telemetry, Update},
    url::Url,
    validate::Config,
    wire::{self, Action},
    MavlinkError, COMMAND, EPISODE, IMU, STATE,
};

mod found;
mod verbs;

/// How long the streams asked of a vehicle may take to reach their rates.
const STREAMS_SETTLE: Duration = Duration::from_secs(3);

use found::PARAM_RETRY;

enum Event {
    Command(VehicleCommand),
    Estop(Request),
    Reset(Request),
    Link(LinkEvent),
    Episode(EpisodeEvent),
    Tick,
    Beat,
}

pub fn run(node: Node, config: Config) -> Result<(), NodeError> {
    let Config {
        params,
        url,
        timing,
    } = config;
    let mut events = node.events::<Event>();
    let listen = params.commands && node.has_input(COMMAND.name());
    if listen {
        events.on_if_wired(COMMAND, Event::Command)?;
    } else if node.has_input(COMMAND.name()) {
        tracing::warn!("commands: false: the wired 'command' input is not listened to");
    }
    // Telemetry only, it cannot stop the vehicle: it does not answer the e-stop as if it could
    // (nor sends a vehicle someone else flies a NAV_LAND).
    if params.commands {
        events.control(keys::ESTOP, Event::Estop)?;
        events.control(keys::ESTOP_RESET, Event::Reset)?;
    }
    let state_out = node.output_for(STATE)?;
    let imu_out = node.output_for(IMU)?;
    if matches!(url, Url::File(_)) {
        // A log is read at once: a consumer started with the flow must be there first.
        imu_out.wait_for_consumer(DEFAULT_CONSUMER_WAIT)?;
    }
    let link = Link::start(&url, events.channel(), Event::Link).map_err(NodeError::operator)?;
    events.on_if_wired(EPISODE, Event::Episode)?;
    events.timer(timing.setpoint_period, || Event::Tick)?;
    events.timer(Duration::from_secs(1), || Event::Beat)?;
    let fresh = if listen {
        Some(FreshInput::new(
            &node,
            COMMAND.name(),
            timing.command_max_age,
        )?)
    } else {
        None
    };
    let pilot = Pilot::new(Settings {
        autopilot: params.autopilot,
        allow_arm: params.allow_arm,
        allow_terminate: params.allow_terminate,
        takeoff_alt_m: params.takeoff_alt_m,
        limits: params.limits,
        command_timeout: timing.command_timeout,
        land_timeout: timing.land_timeout,
    });
    tracing::info!(
        "waiting for a vehicle's HEARTBEAT on {url} (at most {:.1} s){}",
        timing.connect_timeout.as_secs_f64(),
        if params.commands {
            ""
        } else {
            "; telemetry only"
        }
    );
    let mut driver = Driver {
        name: node.name().to_owned(),
        commands: params.commands,
        imu_hz: params.imu_hz,
        setpoint_hz: params.setpoint_hz,
        setpoint_period: timing.setpoint_period,
        last_setpoint: None,
        connect_timeout: timing.connect_timeout,
        heartbeat_timeout: timing.heartbeat_timeout,
        url,
        started: Instant::now(),
        link,
        telemetry: Telemetry::default(),
        pilot,
        state_out,
        imu_out,
        fresh,
        rejects: Rejects::default(),
        refused: 0,
        alive: false,
        slow_heartbeat_said: false,
        streams_asked: None,
        failsafe_param: None,
        param_asked: None,
        acted: (0, 0),
        source: ControlSource::None,
        episode_id: 0,
        messages: 0,
        actions: Vec::new(),
    };
    let served = driver.serve(&mut events);
    // Undeclares the inputs and the verbs: nothing more is obeyed.
    drop(events);
    driver.land_on_stop();
    if let Some(summary) = driver.rejects.summary() {
        tracing::warn!("{summary}");
    }
    if let Some(summary) = driver.fresh.as_ref().and_then(FreshInput::summary) {
        tracing::warn!("{summary}");
    }
    let unparsed = driver
        .link
        .unparsed
        .load(std::sync::atomic::Ordering::Relaxed);
    tracing::info!(
        "{} MAVLink messages read, {unparsed} unparsed, {} not sent (no link)",
        driver.messages,
        driver.link.unsent
    );
    served
}

struct Driver {
    name: String,
    commands: bool,
    imu_hz: f64,
    setpoint_hz: f64,
    setpoint_period: Duration,
    /// When the last command's own setpoint went out.
    last_setpoint: Option<Instant>,
    connect_timeout: Duration,
    heartbeat_timeout: Duration,
    url: Url,
    started: Instant,
    link: Link,
    telemetry: Telemetry,
    pilot: Pilot,
    state_out: Output<VehicleState>,
    imu_out: Output<Imu>,
    fresh: Option<FreshInput>,
    rejects: Rejects,
    /// Commands not acted on for a reason other than absurdity (logged at powers of two).
    refused: u64,
    /// The vehicle's heartbeat is fresh.
    alive: bool,
    /// Its heartbeat was found slower than `heartbeat_timeout_s` allows, and that was said.
    slow_heartbeat_said: bool,
    /// When the vehicle's streams were last asked for.
    streams_asked: Option<Instant>,
    /// The autopilot's command-loss timeout, once read.
    failsafe_param: Option<f32>,
    param_asked: Option<Instant>,
    acted: (u64, u64),
    source: ControlSource,
    episode_id: u64,
    messages: u64,
    actions: Vec<Action>,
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
                Event::Estop(request) => self.estop(request, now),
                Event::Reset(request) => self.reset(request),
                Event::Link(LinkEvent::Message(header, message)) => {
                    self.message(&header, &message, now)?;
                }
                Event::Link(LinkEvent::Down(reason)) => {
                    tracing::warn!("link {}: {reason}; reconnecting", self.url);
                }
                Event::Link(LinkEvent::Up) => tracing::info!("link {}: connected", self.url),
                Event::Link(LinkEvent::Ended) => {
                    tracing::info!(
                        "end of the telemetry log {} ({} messages): stopping",
                        self.url,
                        self.messages
                    );
                    return Ok(());
                }
                Event::Episode(e) => self.episode_id = e.episode_id,
                Event::Tick => self.tick(now)?,
                Event::Beat => {
                    if self.url.is_network() || matches!(self.url, Url::Serial { .. }) {
                        self.link.send(&wire::heartbeat());
                    }
                }
            }
        }
        Ok(())
    }

    fn command(&mut self, c: &VehicleCommand, now: Instant) {
        let mut out = std::mem::take(&mut self.actions);
        match self.pilot.command(c, now, &self.telemetry, &mut out) {
            Ok(()) => {
                self.acted = (c.header.stamp_ns, now_ns());
                self.source = c.source;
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
                        Refusal::EStopped => {
                            "in e-stop; reset with `hitl-flow estop FLOW --reset`".to_owned()
                        }
                        Refusal::NoAutopilotFailsafe => format!(
                            "the autopilot's {} is 0 or unread: it has no command-loss \
                             failsafe of its own",
                            self.pilot.autopilot().loss_timeout_param()
                        ),
                        Refusal::NotAirborne => {
                            "this driver has not taken the vehicle off (on the ground, or \
                             flown by someone else): take off first"
                                .into()
                        }
                        Refusal::NonFinite(_) => String::new(),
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
        if out.iter().any(|a| matches!(a, Action::Setpoint(_))) {
            self.last_setpoint = Some(now);
        }
        self.send(&mut out, now);
        self.actions = out;
    }

    fn send(&mut self, out: &mut Vec<Action>, now: Instant) {
        let Some(target) = self.telemetry.target else {
            out.clear();
            return;
        };
        let boot_ms = u32::try_from(now.saturating_duration_since(self.started).as_millis())
            .unwrap_or(u32::MAX);
        for action in out.drain(..) {
            match action {
                Action::Setpoint(_) => {}
                Action::SetMode(mode) => tracing::info!(
                    "asking for {}",
                    self.pilot
                        .autopilot()
                        .mode_name(self.pilot.autopilot().custom_mode(mode))
                ),
                other => tracing::info!("sending {other:?}"),
            }
            let message = wire::message(action, self.pilot.autopilot(), target, boot_ms);
            self.link.send(&message);
        }
    }

    fn message(
        &mut self,
        header: &MavHeader,
        message: &MavMessage,
        now: Instant,
    ) -> Result<(), NodeError> {
        self.messages += 1;
        match self.telemetry.update(header, message, now) {
            Update::Found => self.found(now),
            Update::Heartbeat | Update::Nothing => {}
            Update::Imu(imu) => {
                if self.alive {
                    self.imu_out.send(imu)?;
                }
            }
            Update::Param { name, value } => self.param(&name, value),
            Update::Ack {
                command,
                accepted,
                result,
            } => {
                if !accepted {
                    tracing::warn!("the autopilot refused {command}: {result}");
                }
            }
        }
        Ok(())
    }

    fn tick(&mut self, now: Instant) -> Result<(), NodeError> {
        let Some(heard) = self.telemetry.heartbeat_at else {
            if now.saturating_duration_since(self.started) >= self.connect_timeout {
                return Err(NodeError::operator(MavlinkError::NoHeartbeat {
                    url: self.url.to_string(),
                    timeout: self.connect_timeout,
                }));
            }
            return Ok(());
        };
        let quiet = now.saturating_duration_since(heard);
        let alive = quiet <= self.heartbeat_limit();
        if alive != self.alive {
            self.alive = alive;
            if alive {
                tracing::info!("heartbeat back: state resumes");
                self.found(now);
            } else {
                tracing::warn!(
                    "heartbeat lost: none for {:.1} s; state stops until it is back",
                    quiet.as_secs_f64()
                );
            }
        }
        if self.commands {
            if self.failsafe_param.is_none()
                && self
                    .param_asked
                    .is_some_and(|at| now.saturating_duration_since(at) >= PARAM_RETRY)
            {
                self.ask_param(now);
            }
            let mut out = std::mem::take(&mut self.actions);
            match self.pilot.tick(now, &self.telemetry, &mut out) {
                Some(Note::ArmRefused) => tracing::warn!(
                    "takeoff: the vehicle is disarmed and allow_arm is false: arm it yourself \
                     (or set allow_arm: true)"
                ),
                Some(Note::Hold(Hold::Hover)) => tracing::warn!("no command: hovering"),
                Some(Note::Hold(Hold::Land)) => tracing::warn!("no command: landing"),
                Some(Note::Hold(Hold::None)) => tracing::info!("commands resumed"),
                Some(Note::LetGo(mode)) => tracing::warn!(
                    "the autopilot is now in {}: someone else flies the vehicle; no command is \
                     acted on until it has landed and takes off again",
                    self.pilot.autopilot().mode_name(mode)
                ),
                None => {}
            }
            if self.pilot.phase == Phase::Landing && !self.telemetry.airborne() {
                tracing::info!("landed");
                self.pilot.phase = Phase::Idle;
            }
            // A command's own setpoint went out lately: the timer's would only double the
            // stream (a telemetry radio's bandwidth); it fills the gaps between commands.
            let lately = self.setpoint_period * 3 / 4;
            if self
                .last_setpoint
                .is_some_and(|at| now.saturating_duration_since(at) < lately)
            {
                out.retain(|a| !matches!(a, Action::Setpoint(_)));
            }
            if self.alive {
                self.send(&mut out, now);
            }
            out.clear();
            self.actions = out;
        }
        if self.alive {
            self.state_out.send(self.state())?;
        }
        Ok(())
    }

    /// How long without a heartbeat is a loss: `heartbeat_timeout_s`, or one and a half of the
    /// vehicle's own heartbeat interval if that is longer (an autopilot that kept 1 Hz for the
    /// 4 Hz asked would otherwise be lost and found every second). Said once when it is.
    fn heartbeat_limit(&mut self) -> Duration {
        let interval = self.telemetry.heartbeat_interval.unwrap_or_default();
        let limit = self.heartbeat_timeout.max(interval * 3 / 2);
        // Until the rates asked have had time to take effect, the autopilot's default is no news.
        let settled = self
            .streams_asked
            .is_some_and(|at| at.elapsed() >= STREAMS_SETTLE);
        if limit > self.heartbeat_timeout && settled && !self.slow_heartbeat_said {
            self.slow_heartbeat_said = true;
            tracing::warn!(
                "the vehicle's HEARTBEAT comes every {:.2} s (4 Hz was asked): a heartbeat counts \
                 as lost after {:.2} s, not heartbeat_timeout_s ({:.2} s)",
                interval.as_secs_f64(),
                limit.as_secs_f64(),
                self.heartbeat_timeout.as_secs_f64()
            );
        }
        limit
    }

    fn state(&self) -> VehicleState {
        let t = &self.telemetry;
        let airborne = t.airborne();
        let mode = match self.pilot.phase {
            Phase::TakingOff => FlightMode::TakingOff,
            Phase::Landing if airborne => FlightMode::Landing,
            Phase::Flying if self.pilot.hold() == Hold::None => FlightMode::Velocity,
            _ if airborne => FlightMode::Hover,
            _ => FlightMode::Landed,
        };
        VehicleState {
            mode,
            velocity_body_m_s: t.velocity_body_m_s(),
            altitude_m: t.altitude_m,
            battery_fraction: t.battery_fraction,
            last_command_source: self.source,
            watchdog_active: self.pilot.hold() != Hold::None,
            episode_id: self.episode_id,
            collided: false,
            command_stamp_ns: self.acted.0,
            command_handled_ns: self.acted.1,
            ..VehicleState::default()
        }
    }
}
