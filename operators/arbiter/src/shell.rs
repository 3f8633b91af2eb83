//! The arbiter operator: a thin shell around the [`machine`](crate::machine). It turns events
//! (human input, policy actions, task status, vehicle state, liveliness, e-stop requests, the
//! control timer) into machine inputs and publishes what the machine decides — at once, not at
//! the next tick, so a takeover reaches the vehicle one hop after the human's input.

use std::{path::Path, time::Duration};

use hitl_runtime::{
    control::{EstopReply, EstopRequest},
    keys, now_ns,
    sdk::{rate_param, seconds_param, ParamsError, Throttle},
    Node, NodeError, Operator, PortSpec, Request,
};
use hitl_schemas::{
    ControlTick, EpisodeEvent, EpisodeEventKind, EpisodeKind, HumanInput, PolicyAction, TaskStatus,
    VehicleCommand, VehicleState,
};
use schemars::JsonSchema;
use serde::Deserialize;

use crate::machine::{
    policy_axes, Arbiter as Machine, Config, HumanSample, Input, Limits, Peer, PolicySample,
    SaveAck, Step,
};

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// `demonstration`: the human flies every episode. `rollout`: the policy flies while the
    /// deadman is held; the human takes over by releasing it or pushing a stick.
    pub episode_kind: EpisodeKind,
    /// Commands and `ControlTick`s per second (the vehicle's watchdog sees them as heartbeat).
    pub control_hz: f64,
    /// No human input for this long (seconds) → failsafe.
    pub human_timeout_s: f64,
    /// A policy action older than this (seconds) never drives.
    pub policy_timeout_s: f64,
    /// No vehicle state for this long (seconds) → failsafe.
    pub vehicle_timeout_s: f64,
    /// A stick past this fraction of full deflection takes control from the policy.
    pub override_threshold: f32,
    /// Failsafe hovers this long (seconds), then lands.
    pub failsafe_land_s: f64,
    /// A failsafe ends by itself once what failed (the human's or the vehicle's link, or the
    /// policy) has been heard again, with the rest, without a break for this long (seconds).
    pub link_recover_s: f64,
    /// After an episode ends, hover this long (seconds) before repositioning.
    pub end_hold_s: f64,
    /// Start the experiment, and each next episode this long (seconds) after repositioning
    /// began, without the human's start button (scripted flows). Absent: wait for the button.
    pub auto_start_s: Option<f64>,
    /// Repeat an episode's start this often (seconds) until the vehicle confirms it.
    pub restart_after_s: f64,
    /// Without a `saved` input: assume an episode's data is saved this long (seconds) after
    /// its end.
    pub save_delay_s: f64,
    /// Full stick in m/s (forward, left, up): the vehicle's limits.
    pub max_velocity_m_s: [f64; 3],
    /// Full yaw stick in degrees per second.
    pub max_yaw_rate_deg_s: f64,
    /// Id of the first episode.
    pub first_episode: u64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            episode_kind: EpisodeKind::Rollout,
            control_hz: 50.0,
            human_timeout_s: 0.25,
            policy_timeout_s: 0.25,
            vehicle_timeout_s: 0.5,
            override_threshold: 0.3,
            failsafe_land_s: 2.0,
            link_recover_s: 0.5,
            end_hold_s: 0.5,
            auto_start_s: None,
            restart_after_s: 1.0,
            save_delay_s: 0.5,
            max_velocity_m_s: [1.5, 1.5, 1.0],
            max_yaw_rate_deg_s: 90.0,
            first_episode: 1,
        }
    }
}

pub struct Arbiter;

enum Event {
    Estop(Request),
    Human(HumanInput),
    Policy(PolicyAction),
    Vehicle(VehicleState),
    Task(TaskStatus),
    Saved(EpisodeEvent),
    Link(Peer, bool),
    Tick,
}

impl Operator for Arbiter {
    const KIND: &'static str = "arbiter";
    const SUMMARY: &'static str =
        "the safety core: decides who drives the vehicle (human, policy, failsafe, e-stop) and runs the episodes";
    type Params = Params;
    const CONTROL_PATH: bool = true;

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::of::<HumanInput>("human"),
            PortSpec::of::<PolicyAction>("policy").optional(),
            PortSpec::of::<VehicleState>("vehicle"),
            PortSpec::of::<TaskStatus>("task").every().optional(),
            PortSpec::of::<EpisodeEvent>("saved").every().optional(),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![
            PortSpec::of::<VehicleCommand>("command"),
            PortSpec::of::<ControlTick>("tick"),
            PortSpec::of::<EpisodeEvent>("episode"),
        ]
    }

    fn check(params: &Params, _base: &Path) -> Result<(), ParamsError> {
        config(params, false).map(|_| ())?;
        tick_period(params).map(|_| ())
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let mut machine = Machine::new(config(&params, node.has_input("saved"))?, now_ns());
        let mut events = node.events::<Event>();
        // Priority when several are ready: e-stop, then the human, then everything else.
        events.control(keys::ESTOP, Event::Estop)?;
        events.input("human", Event::Human)?;
        if node.has_input("policy") {
            events.input("policy", Event::Policy)?;
        }
        events.input("vehicle", Event::Vehicle)?;
        if node.has_input("task") {
            events.input("task", Event::Task)?;
        }
        if node.has_input("saved") {
            events.input("saved", Event::Saved)?;
        }
        for (input, peer) in [
            ("human", Peer::Human),
            ("policy", Peer::Policy),
            ("vehicle", Peer::Vehicle),
        ] {
            if let Some(operator) = node.input_source(input) {
                events.liveliness(operator, move |alive| Event::Link(peer, alive))?;
            }
        }
        events.timer(tick_period(&params)?, || Event::Tick)?;
        let mut out = Outputs {
            command: node.output("command")?,
            tick: node.output("tick")?,
            episode: node.output("episode")?,
        };
        tracing::info!(
            "{} episodes; waiting in {}",
            params.episode_kind.name(),
            machine.state().name()
        );
        let mut refused_actions = Throttle::default();
        while let Some(event) = events.next() {
            let now = event.received_ns;
            let (input, request) = match event.value {
                Event::Estop(request) => {
                    let reset = request
                        .json::<Option<EstopRequest>>()
                        .ok()
                        .flatten()
                        .unwrap_or_default()
                        .reset;
                    (
                        if reset {
                            Input::EstopReset
                        } else {
                            Input::Estop
                        },
                        Some((request, reset)),
                    )
                }
                Event::Human(h) => (Input::Human(HumanSample::from_input(&h, now)), None),
                Event::Policy(action) => match policy_axes(&action.action) {
                    Some(axes) => (
                        Input::Policy(PolicySample {
                            received_ns: now,
                            axes,
                            trace: action.trace,
                        }),
                        None,
                    ),
                    None => {
                        if let Some(count) = refused_actions.hit() {
                            tracing::warn!(
                                "policy action {} has {} values or a non-finite one; ignored \
                                 ({count} so far)",
                                action.header.seq,
                                action.action.len()
                            );
                        }
                        continue;
                    }
                },
                Event::Vehicle(state) => (
                    Input::Vehicle {
                        received_ns: now,
                        mode: state.mode,
                        episode_id: state.episode_id,
                    },
                    None,
                ),
                Event::Task(status) => (
                    Input::Task {
                        episode_id: status.episode_id,
                        outcome: status.outcome,
                    },
                    None,
                ),
                // A discarded episode has nothing left to save: the wait for it is over too.
                Event::Saved(e)
                    if matches!(
                        e.kind,
                        EpisodeEventKind::Saved | EpisodeEventKind::Discarded
                    ) =>
                {
                    (
                        Input::Saved {
                            episode_id: e.episode_id,
                        },
                        None,
                    )
                }
                Event::Saved(_) => continue,
                Event::Link(peer, alive) => {
                    let what = if alive { "is alive" } else { "is gone" };
                    tracing::info!("{} ({}) {what}", peer.name(), operator_of(&node, peer));
                    (
                        if alive {
                            Input::PeerAlive(peer)
                        } else {
                            Input::PeerLost(peer)
                        },
                        None,
                    )
                }
                Event::Tick => (Input::Tick, None),
            };
            let step = machine.step(now, input);
            out.publish(step)?;
            if let Some((request, reset)) = request {
                let state = machine.state().name();
                request.reply(&EstopReply {
                    ok: true,
                    operator: node.name().into(),
                    state: state.into(),
                    message: if reset {
                        format!("e-stop reset requested; now {state}")
                    } else {
                        "e-stop: the vehicle lands in place; `hitl-flow estop --reset` to leave"
                            .into()
                    },
                });
            }
        }
        Ok(())
    }
}

fn operator_of(node: &Node, peer: Peer) -> String {
    node.input_source(peer.name()).unwrap_or("?").to_string()
}

struct Outputs {
    command: hitl_runtime::Output<VehicleCommand>,
    tick: hitl_runtime::Output<ControlTick>,
    episode: hitl_runtime::Output<EpisodeEvent>,
}

impl Outputs {
    /// The command first: it is what the vehicle waits for.
    fn publish(&mut self, step: Step) -> Result<(), NodeError> {
        let mut command_ns = 0;
        if let Some(command) = step.command {
            command_ns = now_ns();
            let mut command = command;
            command.header.stamp_ns = command_ns;
            self.command.send(command)?;
        }
        if let Some((from, trigger, to)) = step.transition {
            tracing::info!("{} → {} ({})", from.name(), to.name(), trigger.name());
        }
        for event in step.events {
            log_event(&event);
            self.episode.send(event)?;
        }
        if let Some(mut tick) = step.tick {
            tick.trace.command_ns = command_ns;
            self.tick.send(tick)?;
        }
        Ok(())
    }
}

fn log_event(event: &EpisodeEvent) {
    let id = event.episode_id;
    match event.kind {
        EpisodeEventKind::Started => {
            tracing::info!("episode {id} ({}) started", event.episode_kind.name())
        }
        EpisodeEventKind::Ended => {
            tracing::info!("episode {id} ended: {}", event.outcome.name())
        }
        EpisodeEventKind::InterventionStarted => {
            tracing::info!("episode {id}: the human took over ({:?})", event.cause)
        }
        EpisodeEventKind::InterventionEnded => {
            tracing::info!("episode {id}: the human handed back to the policy")
        }
        _ => {}
    }
}

fn invalid(path: &str, message: String) -> ParamsError {
    ParamsError::Invalid {
        path: path.into(),
        message,
    }
}

fn tick_period(params: &Params) -> Result<Duration, ParamsError> {
    rate_param("control_hz", params.control_hz, 1000.0)
}

/// Seconds as ns, for a duration param: finite, ≥ 0 and under an hour.
fn ns(field: &str, seconds: f64) -> Result<u64, ParamsError> {
    let hour = Duration::ZERO..Duration::from_secs(3600);
    Ok(seconds_param(field, seconds, hour)?.as_nanos() as u64)
}

fn config(params: &Params, saved_input: bool) -> Result<Config, ParamsError> {
    if !(params.override_threshold > 0.0 && params.override_threshold < 1.0) {
        return Err(invalid(
            "override_threshold",
            format!("must be in (0, 1), got {}", params.override_threshold),
        ));
    }
    for (i, v) in params.max_velocity_m_s.iter().enumerate() {
        if !(v.is_finite() && *v >= 0.0 && *v <= 100.0) {
            return Err(invalid(
                &format!("max_velocity_m_s[{i}]"),
                format!("must be m/s in [0, 100], got {v}"),
            ));
        }
    }
    if !(params.max_yaw_rate_deg_s.is_finite()
        && (0.0..=3600.0).contains(&params.max_yaw_rate_deg_s))
    {
        return Err(invalid(
            "max_yaw_rate_deg_s",
            format!(
                "must be °/s in [0, 3600], got {}",
                params.max_yaw_rate_deg_s
            ),
        ));
    }
    let human_timeout_ns = ns("human_timeout_s", params.human_timeout_s)?;
    if human_timeout_ns == 0 {
        return Err(invalid("human_timeout_s", "must be positive".into()));
    }
    Ok(Config {
        episode_kind: params.episode_kind,
        human_timeout_ns,
        policy_timeout_ns: ns("policy_timeout_s", params.policy_timeout_s)?,
        vehicle_timeout_ns: ns("vehicle_timeout_s", params.vehicle_timeout_s)?,
        override_threshold: params.override_threshold,
        failsafe_land_after_ns: ns("failsafe_land_s", params.failsafe_land_s)?,
        link_recover_ns: ns("link_recover_s", params.link_recover_s)?,
        end_hold_ns: ns("end_hold_s", params.end_hold_s)?,
        auto_start_after_ns: params
            .auto_start_s
            .map(|s| ns("auto_start_s", s))
            .transpose()?,
        restart_after_ns: ns("restart_after_s", params.restart_after_s)?,
        save_ack: if saved_input {
            SaveAck::Input
        } else {
            SaveAck::Delay(ns("save_delay_s", params.save_delay_s)?)
        },
        limits: Limits {
            max_velocity_m_s: params.max_velocity_m_s,
            max_yaw_rate_rad_s: params.max_yaw_rate_deg_s.to_radians(),
        },
        first_episode: params.first_episode,
    })
}
