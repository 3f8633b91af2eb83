//! The machine itself: [`Arbiter::step`] records an input, makes at most one transition, and
//! says what to send.

mod emit;
mod guards;
mod transition;

use hitl_schemas::{
    ControlSource, ControlTick, EpisodeEvent, EpisodeKind, FlightMode, InterventionCause,
    TaskOutcome, VehicleCommand,
};

use super::input::sanitise_axes;
use super::output::Link;
use super::{Config, HumanSample, Input, Limits, Peer, PolicySample, State, Trigger};

/// How far `now_ns` may step back and still count as no time passing: events served out of
/// the order they arrived in (by priority) carry slightly earlier receipt times. A clock that
/// jumps back further makes every sample stale — no age measured across the jump can be
/// trusted — so a flying vehicle goes to `Failsafe`. Within the slack the machine's time stands
/// still, so ages are never shortened by more than this.
pub const CLOCK_SLACK_NS: u64 = 100_000_000;

/// What one step produced. Headers are left default: the shell stamps them.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The command to send now, if this step calls for one (every `Tick`; a human input while
    /// the human flies; a policy output while the policy flies; any state change).
    pub command: Option<VehicleCommand>,
    /// On every `Tick`.
    pub tick: Option<ControlTick>,
    pub events: Vec<EpisodeEvent>,
    /// `(from, why, to)`, a row of [`TRANSITIONS`](super::TRANSITIONS).
    pub transition: Option<(State, Trigger, State)>,
}

#[derive(Debug, Clone, Copy)]
struct Episode {
    id: u64,
    kind: EpisodeKind,
    /// When `Started` was last sent.
    started_sent_ns: u64,
    /// The policy may take (back) control: set at the start and by each deadman release,
    /// cleared by a stick override.
    armed: bool,
    /// The human has taken over from the policy, and why.
    intervention: Option<InterventionCause>,
}

/// What this step's input says beyond the samples it brings.
#[derive(Debug, Clone, Copy, Default)]
struct Seen {
    estop: bool,
    reset: bool,
    task_end: Option<TaskOutcome>,
}

#[derive(Debug, Clone)]
pub struct Arbiter {
    config: Config,
    /// The machine's time: the latest `now_ns`, unless the clock jumped back further than
    /// [`CLOCK_SLACK_NS`].
    clock_ns: u64,
    state: State,
    entered_ns: u64,
    human: Link<HumanSample>,
    policy: Link<PolicySample>,
    /// Flight mode and episode id.
    vehicle: Link<(FlightMode, u64)>,
    /// The episode the task last reported on.
    task_episode: Option<u64>,
    /// The start button went down in this step's human input.
    start_pressed: bool,
    /// The end button went down and has not been acted on (kept across a takeover).
    end_pressed: bool,
    start_down: bool,
    end_down: bool,
    episode: Option<Episode>,
    next_episode: u64,
    /// The last episode whose data is not saved yet, and when it ended.
    unsaved: Option<(u64, u64)>,
    /// Start the next episode once airborne (after `Sleep`).
    pending_start: bool,
    /// Why `Failsafe` was entered (the trigger into it), while in it.
    failsafe_cause: Option<Trigger>,
    /// Since when the human and the vehicle have both been fresh without a break (`None` while
    /// either is stale): a link `Failsafe` ends `link_recover_ns` after this.
    links_fresh_since: Option<u64>,
    /// Since when the policy has been fresh without a break (`None` while stale): a stale
    /// policy's `Failsafe` ends `link_recover_ns` after this and `links_fresh_since`, whichever
    /// is later.
    policy_fresh_since: Option<u64>,
    /// Auto start takes off from `Landed` only before the experiment started.
    experiment_started: bool,
    takeoff_source: ControlSource,
    tick_id: u64,
}

impl Arbiter {
    /// A new override threshold and rate limits (`hitl-flow param set`), made safe as at start;
    /// the rest of the config — timeouts, the episode kind — stays as it started.
    pub fn retune(&mut self, override_threshold: f32, limits: Limits) {
        self.config = Config {
            override_threshold,
            limits,
            ..self.config
        }
        .sanitised();
    }

    /// An arbiter in `Landed`.
    pub fn new(config: Config, now_ns: u64) -> Arbiter {
        let config = config.sanitised();
        Arbiter {
            clock_ns: now_ns,
            state: State::Landed,
            entered_ns: now_ns,
            human: Link::new(),
            policy: Link::new(),
            vehicle: Link::new(),
            task_episode: None,
            start_pressed: false,
            end_pressed: false,
            start_down: false,
            end_down: false,
            episode: None,
            next_episode: config.first_episode,
            unsaved: None,
            pending_start: false,
            failsafe_cause: None,
            links_fresh_since: None,
            policy_fresh_since: None,
            experiment_started: false,
            takeoff_source: ControlSource::Script,
            tick_id: 0,
            config,
        }
    }

    pub fn state(&self) -> State {
        self.state
    }

    /// The episode running now (in `Manual` or `Autonomous`).
    pub fn episode(&self) -> Option<(u64, EpisodeKind)> {
        self.episode.map(|e| (e.id, e.kind))
    }

    pub fn step(&mut self, now_ns: u64, input: Input) -> Step {
        if now_ns.saturating_add(CLOCK_SLACK_NS) < self.clock_ns {
            self.clock_went_back(now_ns);
            self.clock_ns = now_ns;
        } else {
            // Served out of arrival order: the same time, not earlier.
            self.clock_ns = self.clock_ns.max(now_ns);
        }
        let before = self.state;
        // By what was known before this input: a link (or the policy) whose data ran out between
        // two steps was stale at some moment in between (freshness only ever runs out while
        // nothing comes).
        let links_held = self.links_fresh();
        let policy_held = self.policy_fresh();
        let seen = self.record(input);
        self.track_links(links_held, policy_held);
        let mut events = Vec::new();
        let transition = self.decide(&seen).map(|(trigger, to)| {
            self.enter(trigger, to, &seen, &mut events);
            (before, trigger, to)
        });
        // A press is acted on in the step it arrives, except an end press that came with a
        // takeover: that one ends the episode on the next step.
        let takeover = matches!(
            transition,
            Some((
                _,
                Trigger::DeadmanReleased | Trigger::StickOverride,
                State::Manual
            ))
        );
        if !takeover {
            self.end_pressed = false;
        }
        self.start_pressed = false;
        self.resend_started(&mut events);

        let command = self.command();
        let changed = transition.is_some();
        let send = match input {
            Input::Tick => true,
            Input::Human(_) => changed || command.source == ControlSource::Human,
            Input::Policy(_) => changed || self.state == State::Autonomous,
            _ => changed,
        };
        let tick = matches!(input, Input::Tick).then(|| {
            let tick = self.control_tick(&command);
            self.tick_id = self.tick_id.saturating_add(1);
            tick
        });
        Step {
            command: send.then_some(command),
            tick,
            events,
            transition,
        }
    }

    /// The clock jumped back beyond the slack: every sample so far counts as stale, and
    /// timers start again.
    fn clock_went_back(&mut self, now_ns: u64) {
        self.human.expire();
        self.policy.expire();
        self.vehicle.expire();
        self.entered_ns = now_ns;
        if let Some(e) = self.episode.as_mut() {
            e.started_sent_ns = now_ns;
        }
        if let Some((id, _)) = self.unsaved {
            self.unsaved = Some((id, now_ns));
        }
    }

    /// Keeps `links_fresh_since` and `policy_fresh_since`: any moment a link (or the policy) is
    /// stale — before this input (`held` false) or after it — starts its streak again.
    fn track_links(&mut self, links_held: bool, policy_held: bool) {
        let now = self.clock_ns;
        let streak = |since: Option<u64>, held: bool, fresh: bool| match (held, fresh) {
            (_, false) => None,
            (true, true) => since.or(Some(now)),
            (false, true) => Some(now),
        };
        self.links_fresh_since = streak(self.links_fresh_since, links_held, self.links_fresh());
        self.policy_fresh_since = streak(self.policy_fresh_since, policy_held, self.policy_fresh());
    }

    fn record(&mut self, input: Input) -> Seen {
        let now = self.clock_ns;
        let mut seen = Seen::default();
        match input {
            Input::Human(sample) => {
                let sample = HumanSample {
                    axes: sanitise_axes(sample.axes),
                    ..sample
                };
                self.start_pressed = sample.start && !self.start_down;
                self.end_pressed |= sample.end && !self.end_down;
                self.start_down = sample.start;
                self.end_down = sample.end;
                if let Some(episode) = self.episode.as_mut().filter(|_| !sample.deadman) {
                    episode.armed = true;
                }
                self.human.hear(sample.received_ns.min(now), sample);
                seen.estop = sample.estop;
            }
            Input::Policy(sample) => {
                let sample = PolicySample {
                    axes: sanitise_axes(sample.axes),
                    ..sample
                };
                self.policy.hear(sample.received_ns.min(now), sample);
            }
            Input::Task {
                episode_id,
                outcome,
            } => {
                self.task_episode = Some(episode_id);
                let current = self.episode.is_some_and(|e| e.id == episode_id);
                if current && outcome != TaskOutcome::Running {
                    seen.task_end = Some(outcome);
                }
            }
            Input::Vehicle {
                received_ns,
                mode,
                episode_id,
            } => self.vehicle.hear(received_ns.min(now), (mode, episode_id)),
            Input::Saved { episode_id } => {
                if self.unsaved.is_some_and(|(id, _)| id == episode_id) {
                    self.unsaved = None;
                }
            }
            Input::Estop => seen.estop = true,
            Input::EstopReset => seen.reset = true,
            Input::PeerLost(peer) => self.set_lost(peer, true),
            Input::PeerAlive(peer) => self.set_lost(peer, false),
            Input::Tick => {}
        }
        seen
    }

    fn set_lost(&mut self, peer: Peer, lost: bool) {
        match peer {
            Peer::Human => self.human.set_lost(lost),
            Peer::Policy => self.policy.set_lost(lost),
            Peer::Vehicle => self.vehicle.set_lost(lost),
        }
    }
}
