//! The arbiter operator: a thin shell around the [`machine`](crate::machine). It turns events
//! (human input, policy actions, task status, vehicle state, liveliness, e-stop requests, the
//! control timer) into machine inputs and publishes what the machine decides — at once, not at
//! the next tick, so a takeover reaches the vehicle one hop after the human's input.

mod inputs;
mod params;

use std::path::Path;

use hitl_schemas::{
    ControlSource, ControlTick, EpisodeEvent, EpisodeEventKind, HumanInput, PolicyAction,
    TaskStatus, VehicleCommand, VehicleState,
};
use hitl_sdk::{
    control::{EstopReply, EstopRequest, RESET_IS_ITS_OWN_VERB},
    keys, now_ns, Cause, FreshInput, In, LiveParams, Node, NodeError, Operator, Optional, Out,
    ParamsError, PortSpec, Rejects, Request,
};

use crate::machine::{Arbiter as Machine, Input, Peer, State, Step, Trigger};
pub use params::{Params, Settings};

pub struct Arbiter;

const HUMAN: In<HumanInput> = In::latest("human");
const POLICY: In<PolicyAction, Optional> = In::latest("policy").optional();
const VEHICLE: In<VehicleState> = In::latest("vehicle");
const TASK: In<TaskStatus, Optional> = In::every("task").optional();
/// The recorder's acknowledgement that an episode is on disk.
const SAVED: In<EpisodeEvent, Optional> = In::every("saved").optional();
const COMMAND: Out<VehicleCommand> = Out::new("command");
const TICK: Out<ControlTick> = Out::new("tick");
const EPISODE: Out<EpisodeEvent> = Out::new("episode");

/// The params `hitl-flow param set` may change while it runs: when a stick takes over, and the
/// vehicle's full rates. Not the timeouts, the rate or the episode kind.
const LIVE: &[&str] = &[
    "override_threshold",
    "max_velocity_m_s",
    "max_yaw_rate_deg_s",
];

enum Event {
    SetParam(Request),
    Estop(Request),
    Reset(Request),
    Human(HumanInput),
    Policy(PolicyAction),
    Vehicle(VehicleState),
    Task(TaskStatus),
    Saved(EpisodeEvent),
    Link(Peer, bool),
    Tick,
}

impl Operator for Arbiter {
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Follows;
    const KIND: &'static str = "arbiter";
    const SUMMARY: &'static str =
        "the safety core: decides who drives the vehicle (human, policy, failsafe, e-stop) and runs the episodes";
    type Params = Params;
    type Config = Settings;
    const CONTROL_PATH: bool = true;

    fn inputs() -> Vec<PortSpec> {
        vec![
            HUMAN.spec(),
            POLICY.spec(),
            VEHICLE.spec(),
            TASK.spec(),
            SAVED.spec(),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![COMMAND.spec(), TICK.spec(), EPISODE.spec()]
    }

    fn configure(params: Params, _base: &Path) -> Result<Settings, ParamsError> {
        params::settings(&params)
    }

    fn run(node: Node, settings: Settings) -> Result<(), NodeError> {
        // Whether to wait for the recorder's acknowledgement and the task's report is the
        // wiring's to say, so that part of the machine's config is made here, not in
        // `configure` (which `hitl-flow check` calls with the params alone).
        let wired = params::Wired {
            saved: node.is_wired(SAVED),
            task: node.is_wired(TASK),
        };
        let config = settings.machine(wired);
        let mut live = LiveParams::new(&node, LIVE, Self::configure);
        let mut machine = Machine::new(config, now_ns());
        let mut events = node.events::<Event>();
        // Priority when several are ready: e-stop, then the human, then everything else.
        events.control(keys::ESTOP, Event::Estop)?;
        events.control(keys::ESTOP_RESET, Event::Reset)?;
        events.on(HUMAN, Event::Human)?;
        events.control(keys::PARAM_SET, Event::SetParam)?;
        events.on_if_wired(POLICY, Event::Policy)?;
        events.on(VEHICLE, Event::Vehicle)?;
        events.on_if_wired(TASK, Event::Task)?;
        events.on_if_wired(SAVED, Event::Saved)?;
        for peer in [Peer::Human, Peer::Policy, Peer::Vehicle] {
            if let Some(operator) = node.input_source(input_of(peer)) {
                events.liveliness(operator, move |alive| Event::Link(peer, alive))?;
            }
        }
        events.timer(settings.tick_period, || Event::Tick)?;
        let mut out = Outputs {
            command: node.output_for(COMMAND)?,
            tick: node.output_for(TICK)?,
            episode: node.output_for(EPISODE)?,
        };
        tracing::info!(
            "{} episodes; waiting in {}",
            config.episode_kind.name(),
            machine.state().name()
        );
        let mut rejects = Rejects::default();
        // A replayed or late stick is not the human's: refused before the machine sees it.
        let mut human_fresh = FreshInput::new(&node, HUMAN.name(), settings.human_max_age)?;
        let mut upstream = Upstream::default();
        while let Some(event) = events.next() {
            let now = event.received_ns;
            let (input, request) = match event.value {
                Event::SetParam(request) => {
                    if let Some(changed) = live.set(request) {
                        let changed = changed.machine(wired);
                        machine.retune(changed.override_threshold, changed.limits);
                    }
                    continue;
                }
                // Every request to the stop verb stops, whatever it carries.
                Event::Estop(request) => (Input::Estop, Some((request, false))),
                Event::Reset(request) => (Input::EstopReset, Some((request, true))),
                Event::Human(h) if !human_fresh.admit(&h.header, now) => continue,
                Event::Human(h) => match inputs::human(&h, now) {
                    Ok(input) => {
                        upstream.human = Cause::of(&h, now);
                        (input, None)
                    }
                    Err(why) => {
                        let seq = h.header.seq;
                        rejects.reject(HUMAN.name(), format_args!("input {seq}: {why}"));
                        continue;
                    }
                },
                Event::Policy(action) => match inputs::policy(&action, now) {
                    Ok(input) => {
                        upstream.policy = Cause::of(&action, now);
                        (input, None)
                    }
                    Err(why) => {
                        let seq = action.header.seq;
                        rejects.reject(POLICY.name(), format_args!("action {seq}: {why}"));
                        continue;
                    }
                },
                Event::Vehicle(state) => match inputs::vehicle(&state, now) {
                    Ok(input) => (input, None),
                    Err(field) => {
                        let seq = state.header.seq;
                        rejects.reject(
                            VEHICLE.name(),
                            format_args!("state {seq}: {field} is not finite"),
                        );
                        continue;
                    }
                },
                Event::Task(status) => (inputs::task(&status), None),
                Event::Saved(e) => match inputs::saved(&e) {
                    Some(input) => (input, None),
                    None => continue,
                },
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
            out.publish(step, &upstream)?;
            if let Some((request, reset)) = request {
                reply_estop(request, reset, machine.state(), node.name());
            }
        }
        for summary in [rejects.summary(), human_fresh.summary()]
            .into_iter()
            .flatten()
        {
            tracing::warn!("{summary}");
        }
        Ok(())
    }
}

/// The input a peer's messages arrive on (its liveliness is that input's source's).
fn input_of(peer: Peer) -> &'static str {
    match peer {
        Peer::Human => HUMAN.name(),
        Peer::Policy => POLICY.name(),
        Peer::Vehicle => VEHICLE.name(),
    }
}

fn operator_of(node: &Node, peer: Peer) -> String {
    node.input_source(input_of(peer)).unwrap_or("?").to_string()
}

/// The latest human input and policy action the machine heard, as what a command computed
/// from them continues (its provenance).
struct Upstream {
    human: Cause,
    policy: Cause,
}

impl Default for Upstream {
    fn default() -> Upstream {
        Upstream {
            human: Cause::Origin,
            policy: Cause::Origin,
        }
    }
}

impl Upstream {
    /// What a command from `source` was computed from: the human's input or the policy's
    /// action; nothing for a scripted, failsafe or e-stop command.
    fn of(&self, source: ControlSource) -> Cause {
        match source {
            ControlSource::Human => self.human.clone(),
            ControlSource::Policy => self.policy.clone(),
            ControlSource::None
            | ControlSource::Script
            | ControlSource::Failsafe
            | ControlSource::Estop => Cause::Origin,
        }
    }
}

struct Outputs {
    command: hitl_sdk::Output<VehicleCommand>,
    tick: hitl_sdk::Output<ControlTick>,
    episode: hitl_sdk::Output<EpisodeEvent>,
}

impl Outputs {
    /// The command first: it is what the vehicle waits for.
    fn publish(&mut self, step: Step, upstream: &Upstream) -> Result<(), NodeError> {
        let sent = match step.command {
            Some(command) => Some(
                self.command
                    .send_from(upstream.of(command.source), command)?,
            ),
            None => None,
        };
        if let Some((from, trigger, to)) = step.transition {
            tracing::info!("{} → {} ({})", from.name(), to.name(), trigger.name());
            if trigger == Trigger::SaveTimedOut {
                tracing::warn!(
                    "the recorder never acknowledged the last episode (save_timeout_s): going \
                     on, but that episode may not be on disk — is the recorder running?"
                );
            }
        }
        for event in step.events {
            log_event(&event);
            self.episode.send(event)?;
        }
        if let Some(mut tick) = step.tick {
            // The command this tick's step sent, as it went (a tick always comes with one).
            if let Some(sent) = sent {
                tick.command_seq = sent.seq;
                tick.command_chain = sent.chain;
            }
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

/// The answer to the stop or the reset verb, from the machine's state after the request: a
/// stop always holds; a reset is `ok` only if it left the e-stop.
fn reply_estop(request: Request, reset: bool, state: State, operator: &str) {
    let (ok, message) = if reset {
        let left = state != State::EStop;
        let message = if left {
            format!("e-stop reset; now {}", state.name())
        } else {
            "refused: the e-stop stays until the human is heard and not holding the controller's \
             e-stop, and the vehicle is down or hovering"
                .to_owned()
        };
        (left, message)
    } else if EstopRequest::asked_reset(&request.payload()) {
        (true, RESET_IS_ITS_OWN_VERB.to_owned())
    } else {
        (
            true,
            "e-stop: the vehicle lands in place; `hitl-flow estop FLOW --reset` to leave"
                .to_owned(),
        )
    };
    request.reply(&EstopReply {
        ok,
        operator: operator.into(),
        state: state.name().into(),
        message,
    });
}
