//! An observer that replays each random input next to the arbiter and checks DESIGN §6's
//! invariants after every step. It knows only what any observer of the inputs knows (raw
//! receipt times against the step's time), not the machine's insides.

use std::collections::HashSet;

use hitl_op_arbiter::{Arbiter, Config, HumanSample, Input, Peer, State, Step, Trigger};
use hitl_op_arbiter::{PolicySample, CLOCK_SLACK_NS, TRANSITIONS};
use hitl_schemas::{
    ControlSource, EpisodeEventKind, EpisodeKind, FlightMode, Header, InterventionCause,
    TaskOutcome, VehicleCommand, Velocity,
};
use proptest::prelude::*;

use super::{Clock, Event};

pub type Row = (State, Trigger, State);

pub struct Model {
    /// As the machine runs it (the test checks limits against the sanitised ones).
    config: Config,
    pub arbiter: Arbiter,
    pub now_ns: u64,
    /// The machine's time by its documented rule: the latest `now_ns`, unless the clock jumped
    /// back further than `CLOCK_SLACK_NS` (then every sample so far counts as stale).
    clock_ns: u64,
    human: Option<HumanSample>,
    policy: Option<PolicySample>,
    vehicle_received_ns: Option<u64>,
    vehicle_mode: Option<FlightMode>,
    lost: HashSet<Peer>,
    /// The trigger that entered `Failsafe`, while the machine is there.
    failsafe_cause: Option<Trigger>,
    /// Since when (on `clock_ns`) this observer has seen the human and the vehicle both fresh
    /// without a break. It sees a link stale only when the machine does too, so this is never
    /// later than the machine's own streak began: it never counts less fresh time than the
    /// machine.
    links_since: Option<u64>,
    /// The same for the policy alone.
    policy_since: Option<u64>,
    /// Between an e-stop and the reset that ends it.
    estopped: bool,
    ticks: u64,
    /// The episode running, per the events so far.
    running: Option<u64>,
    last_started: Option<u64>,
    /// The episode the vehicle last said it was reset for, and the one the task last reported.
    vehicle_episode: Option<u64>,
    task_episode: Option<u64>,
    /// Every transition seen.
    pub rows: HashSet<Row>,
}

fn sanitise(axes: [f32; 4]) -> [f32; 4] {
    axes.map(|a| {
        if a.is_finite() {
            a.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    })
}

impl Model {
    pub fn new(config: Config, now_ns: u64) -> Model {
        Model {
            config: config.sanitised(),
            arbiter: Arbiter::new(config, now_ns),
            now_ns,
            clock_ns: now_ns,
            human: None,
            policy: None,
            vehicle_received_ns: None,
            vehicle_mode: None,
            lost: HashSet::new(),
            failsafe_cause: None,
            links_since: None,
            policy_since: None,
            estopped: false,
            ticks: 0,
            running: None,
            last_started: None,
            vehicle_episode: None,
            task_episode: None,
            rows: HashSet::new(),
        }
    }

    fn human_fresh(&self) -> bool {
        let timeout = self.config.human_timeout_ns;
        !self.lost.contains(&Peer::Human)
            && self
                .human
                .is_some_and(|h| self.now_ns.saturating_sub(h.received_ns) < timeout)
    }

    fn policy_fresh(&self) -> bool {
        let timeout = self.config.policy_timeout_ns;
        !self.lost.contains(&Peer::Policy)
            && self
                .policy
                .is_some_and(|p| self.now_ns.saturating_sub(p.received_ns) <= timeout)
    }

    fn vehicle_fresh(&self) -> bool {
        let timeout = self.config.vehicle_timeout_ns;
        !self.lost.contains(&Peer::Vehicle)
            && self
                .vehicle_received_ns
                .is_some_and(|at| self.now_ns.saturating_sub(at) < timeout)
    }

    /// Whether the vehicle will still count as heard `dt` from now, with nothing heard from it
    /// meanwhile.
    pub fn vehicle_fresh_after(&self, dt: u64) -> bool {
        let timeout = self.config.vehicle_timeout_ns;
        let then = self.now_ns.saturating_add(dt);
        !self.lost.contains(&Peer::Vehicle)
            && self
                .vehicle_received_ns
                .is_some_and(|at| then.saturating_sub(at) < timeout)
    }

    fn links_fresh(&self) -> bool {
        self.human_fresh() && self.vehicle_fresh()
    }

    /// How far the machine's clock is ahead of `now_ns`: a clock that stepped back by less than
    /// `CLOCK_SLACK_NS` leaves the machine at its latest time, so silence counts from there.
    pub fn clock_lead_ns(&self) -> u64 {
        self.clock_ns.saturating_sub(self.now_ns)
    }

    /// How long the human and the vehicle have been fresh without a break (never less than the
    /// machine counts).
    pub fn links_fresh_for(&self) -> Option<u64> {
        self.links_since.map(|s| self.clock_ns.saturating_sub(s))
    }

    /// How long the human, the vehicle and the policy have all been fresh without a break
    /// (never less than the machine counts).
    pub fn all_fresh_for(&self) -> Option<u64> {
        let since = self
            .links_since
            .zip(self.policy_since)
            .map(|(l, p)| l.max(p));
        since.map(|s| self.clock_ns.saturating_sub(s))
    }

    /// What `LinksRestored` waits for after a failsafe with this cause, so far: how long it has
    /// been back (`None`: not back, or a cause that never recovers by itself).
    pub fn recovered_for(&self) -> Option<u64> {
        match self.failsafe_cause {
            Some(Trigger::HumanStale | Trigger::VehicleStale) => self.links_fresh_for(),
            Some(Trigger::PolicyStale) => self.all_fresh_for(),
            _ => None,
        }
    }

    fn velocity(&self, axes: [f32; 4]) -> Velocity {
        let l = &self.config.limits;
        Velocity {
            vx_m_s: f64::from(axes[0]) * l.max_velocity_m_s[0],
            vy_m_s: f64::from(axes[1]) * l.max_velocity_m_s[1],
            vz_m_s: f64::from(axes[2]) * l.max_velocity_m_s[2],
            yaw_rate_rad_s: f64::from(axes[3]) * l.max_yaw_rate_rad_s,
        }
    }

    fn record(&mut self, input: Input) {
        match input {
            Input::Human(h) => {
                self.human = Some(HumanSample {
                    axes: sanitise(h.axes),
                    ..h
                });
                self.lost.remove(&Peer::Human);
            }
            Input::Policy(p) => {
                self.policy = Some(PolicySample {
                    axes: sanitise(p.axes),
                    ..p
                });
                self.lost.remove(&Peer::Policy);
            }
            Input::Vehicle {
                received_ns,
                mode,
                episode_id,
            } => {
                self.vehicle_episode = Some(episode_id);
                self.vehicle_received_ns = Some(received_ns);
                self.vehicle_mode = Some(mode);
                self.lost.remove(&Peer::Vehicle);
            }
            Input::PeerLost(peer) => {
                self.lost.insert(peer);
            }
            Input::PeerAlive(peer) => {
                self.lost.remove(&peer);
            }
            Input::Task { episode_id, .. } => self.task_episode = Some(episode_id),
            _ => {}
        }
    }

    /// A `param set` while it runs: the new threshold and limits, for the machine and for the
    /// checks of every command after it.
    pub fn retune(&mut self, override_threshold: f32, limits: hitl_op_arbiter::Limits) {
        self.arbiter.retune(override_threshold, limits);
        self.config = Config {
            override_threshold,
            limits,
            ..self.config
        }
        .sanitised();
    }

    /// Runs one input through the arbiter and checks everything that must hold after it.
    pub fn step(&mut self, clock: Clock, event: Event) -> Result<Step, TestCaseError> {
        self.now_ns = clock.apply(self.now_ns);
        let jumped_back = self.now_ns.saturating_add(CLOCK_SLACK_NS) < self.clock_ns;
        self.clock_ns = if jumped_back {
            self.now_ns
        } else {
            self.clock_ns.max(self.now_ns)
        };
        // Fresh up to now by the samples before this input (a gap between steps shows here).
        let links_held = !jumped_back && self.links_fresh();
        let policy_held = !jumped_back && self.policy_fresh();
        let input = event.input(self.now_ns);
        let before = self.arbiter.state();
        let step = self.arbiter.step(self.now_ns, input);
        let after = self.arbiter.state();
        self.record(input);
        let now = self.clock_ns;
        let streak = |since: Option<u64>, held: bool, fresh: bool| match (held, fresh) {
            (_, false) => None,
            (true, true) => since.or(Some(now)),
            (false, true) => Some(now),
        };
        self.links_since = streak(self.links_since, links_held, self.links_fresh());
        self.policy_since = streak(self.policy_since, policy_held, self.policy_fresh());
        self.check_transition(before, after, &step, input)?;
        if let Some(command) = &step.command {
            self.check_command(after, command)?;
        }
        self.check_takeover(before, &step, input)?;
        self.check_estop(before, after, &step, input)?;
        // (d) Stale human or vehicle: never flying under anyone's control but the failsafe's.
        if !self.human_fresh() || !self.vehicle_fresh() {
            prop_assert!(
                matches!(after, State::Landed | State::EStop | State::Failsafe),
                "stale link but {after:?} (human fresh {}, vehicle fresh {})",
                self.human_fresh(),
                self.vehicle_fresh()
            );
        }
        self.check_tick(after, &step, input)?;
        self.check_events(after, &step)?;
        Ok(step)
    }

    /// (f) Every transition is a row of the table and says where the machine went.
    fn check_transition(
        &mut self,
        before: State,
        after: State,
        step: &Step,
        input: Input,
    ) -> Result<(), TestCaseError> {
        match step.transition {
            Some(row) => {
                prop_assert!(TRANSITIONS.contains(&row), "{row:?} is not in the table");
                self.check_failsafe_exit(row)?;
                prop_assert_eq!((row.0, row.2), (before, after));
                prop_assert!(step.command.is_some(), "{:?} sent no command", row);
                self.rows.insert(row);
            }
            None => prop_assert_eq!(after, before),
        }
        // Commands go out when the human or the policy steers.
        let steering = match input {
            Input::Human(_) => matches!(after, State::Manual | State::Repositioning),
            Input::Policy(_) => after == State::Autonomous,
            _ => false,
        };
        prop_assert!(
            !steering || step.command.is_some(),
            "no command in {after:?}"
        );
        Ok(())
    }

    /// Only a fresh human's stick (not the deadman, not the policy) leaves the failsafe, or
    /// what failed being fresh without a break for `link_recover_ns` since: both links after a
    /// stale link (whatever the policy does), both links and the policy after a stale policy;
    /// or the e-stop. Out of it to the ground if the vehicle last said it is down, else to the
    /// human (`repositioning`), never straight to the policy.
    fn check_failsafe_exit(&mut self, row: Row) -> Result<(), TestCaseError> {
        let (from, trigger, to) = row;
        if from == State::Failsafe {
            prop_assert!(
                matches!(
                    trigger,
                    Trigger::HumanTookOver | Trigger::LinksRestored | Trigger::Estop
                ),
                "{:?} left the failsafe",
                trigger
            );
        }
        match trigger {
            Trigger::HumanTookOver => {
                let threshold = self.config.override_threshold;
                let deflected = self
                    .human
                    .is_some_and(|h| h.axes.iter().any(|a| a.abs() > threshold));
                prop_assert!(deflected && self.links_fresh());
            }
            Trigger::LinksRestored => {
                let cause = self.failsafe_cause;
                prop_assert!(
                    matches!(
                        cause,
                        Some(Trigger::HumanStale | Trigger::VehicleStale | Trigger::PolicyStale)
                    ),
                    "links restored after a {:?} failsafe",
                    cause
                );
                prop_assert!(self.links_fresh(), "links restored but one is stale");
                if cause == Some(Trigger::PolicyStale) {
                    prop_assert!(self.policy_fresh(), "restored with a stale policy");
                }
                let fresh_for = self.recovered_for();
                let recover = self.config.link_recover_ns;
                prop_assert!(
                    fresh_for.is_some_and(|d| d >= recover),
                    "restored after a {:?} failsafe with {:?} ns fresh, not {} ns",
                    cause,
                    fresh_for,
                    recover
                );
            }
            _ => {}
        }
        if matches!(trigger, Trigger::HumanTookOver | Trigger::LinksRestored) {
            let down = matches!(
                self.vehicle_mode,
                None | Some(FlightMode::Landed | FlightMode::Kill)
            );
            let resume = if down {
                State::Landed
            } else {
                State::Repositioning
            };
            prop_assert_eq!(to, resume);
        }
        if to == State::Failsafe {
            self.failsafe_cause = Some(trigger);
            // The wait counts from the failsafe on: the machine's streak that decides (the
            // links' after a stale link, the policy's after a stale policy) begins after it.
            let entered = self.clock_ns;
            self.links_since = self.links_since.map(|s| s.max(entered));
            self.policy_since = self.policy_since.map(|s| s.max(entered));
        } else if from == State::Failsafe {
            self.failsafe_cause = None;
        }
        Ok(())
    }

    fn check_command(&self, after: State, command: &VehicleCommand) -> Result<(), TestCaseError> {
        // (e) Every command says who made it and stays within the limits.
        prop_assert_ne!(command.source, ControlSource::None);
        prop_assert_eq!(command.header, Header::default());
        let v = command.velocity;
        let l = &self.config.limits;
        let pairs = [
            (v.vx_m_s, l.max_velocity_m_s[0]),
            (v.vy_m_s, l.max_velocity_m_s[1]),
            (v.vz_m_s, l.max_velocity_m_s[2]),
            (v.yaw_rate_rad_s, l.max_yaw_rate_rad_s),
        ];
        for (value, limit) in pairs {
            prop_assert!(
                value.is_finite() && value.abs() <= limit,
                "{value} beyond {limit}"
            );
        }
        // (a) The policy flies only in a rollout, Autonomous, with a fresh human holding the
        // deadman now and a fresh policy output — and exactly that output.
        if command.source == ControlSource::Policy {
            prop_assert_eq!(after, State::Autonomous);
            prop_assert_eq!(self.config.episode_kind, EpisodeKind::Rollout);
            prop_assert!(self.human.is_some_and(|h| h.deadman), "deadman not held");
            prop_assert!(self.human_fresh(), "policy command with a stale human");
            prop_assert!(self.policy_fresh(), "stale policy output sent");
            let axes = self.policy.map(|p| p.axes).unwrap_or_default();
            prop_assert_eq!(command.velocity, self.velocity(axes));
            prop_assert_eq!(command.mode, FlightMode::Velocity);
        }
        // Nothing but the policy flies in Autonomous (no fallback needed).
        if after == State::Autonomous {
            prop_assert_eq!(command.source, ControlSource::Policy);
        }
        Ok(())
    }

    /// (b) A human input that releases the deadman or deflects a stick gets the human (or a
    /// safer source) the command of that very step.
    fn check_takeover(
        &self,
        before: State,
        step: &Step,
        input: Input,
    ) -> Result<(), TestCaseError> {
        let Input::Human(sample) = input else {
            return Ok(());
        };
        let threshold = self.config.override_threshold;
        let deflected = sanitise(sample.axes).iter().any(|a| a.abs() > threshold);
        if sample.deadman && !deflected {
            return Ok(());
        }
        if let Some(command) = &step.command {
            prop_assert_ne!(command.source, ControlSource::Policy);
        }
        if before == State::Autonomous {
            let source = step.command.as_ref().map(|c| c.source);
            prop_assert!(
                matches!(
                    source,
                    Some(ControlSource::Human | ControlSource::Failsafe | ControlSource::Estop)
                ),
                "takeover answered with {source:?}"
            );
        }
        Ok(())
    }

    /// (c) An e-stop is obeyed at once and holds until a reset.
    fn check_estop(
        &mut self,
        before: State,
        after: State,
        step: &Step,
        input: Input,
    ) -> Result<(), TestCaseError> {
        let estop = match input {
            Input::Estop => true,
            Input::Human(h) => h.estop,
            _ => false,
        };
        if estop {
            prop_assert_eq!(after, State::EStop);
            prop_assert!(before == State::EStop || step.command.is_some());
            self.estopped = true;
        }
        if let Some((_, Trigger::EstopReset, _)) = step.transition {
            prop_assert!(matches!(input, Input::EstopReset));
            prop_assert!(self.human_fresh() && !self.human.is_some_and(|h| h.estop));
            self.estopped = false;
        }
        if self.estopped {
            prop_assert_eq!(after, State::EStop);
            if let Some(command) = &step.command {
                let sent = (command.mode, command.source);
                prop_assert_eq!(sent, (FlightMode::Landing, ControlSource::Estop));
                prop_assert_eq!(command.velocity, Velocity::default());
            }
        }
        Ok(())
    }

    fn check_tick(&mut self, after: State, step: &Step, input: Input) -> Result<(), TestCaseError> {
        if !matches!(input, Input::Tick) {
            prop_assert!(step.tick.is_none());
            return Ok(());
        }
        let (Some(command), Some(tick)) = (&step.command, &step.tick) else {
            return Err(TestCaseError::fail(
                "a tick without a command and a ControlTick",
            ));
        };
        prop_assert_eq!(tick.tick_id, self.ticks);
        self.ticks += 1;
        prop_assert_eq!(tick.state.as_str(), after.name());
        prop_assert_eq!(tick.source, command.source);
        prop_assert_eq!(tick.executed_command, command.velocity);
        let episode = self.arbiter.episode();
        prop_assert_eq!(tick.episode_id, episode.map_or(0, |e| e.0));
        prop_assert_eq!(tick.episode_kind, episode.map(|e| e.1));
        prop_assert_eq!(tick.deadman, self.human.is_some_and(|h| h.deadman));
        let human = self
            .human
            .map(|h| self.velocity(h.axes))
            .unwrap_or_default();
        prop_assert_eq!(tick.human_command, human);
        if tick.policy_command.is_some() {
            prop_assert!(self.policy_fresh());
            let axes = self.policy.map(|p| p.axes).unwrap_or_default();
            prop_assert_eq!(tick.policy_command, Some(self.velocity(axes)));
        }
        if tick.intervention {
            prop_assert_eq!(after, State::Manual);
            prop_assert_eq!(self.config.episode_kind, EpisodeKind::Rollout);
            prop_assert_ne!(tick.intervention_cause, InterventionCause::None);
        }
        Ok(())
    }

    /// Episodes start in order, end once, and interventions happen inside rollouts; a start
    /// is announced again only while the vehicle or (where it judges) the task has not
    /// confirmed it.
    fn check_events(&mut self, after: State, step: &Step) -> Result<(), TestCaseError> {
        for event in &step.events {
            prop_assert_eq!(event.episode_kind, self.config.episode_kind);
            prop_assert_eq!(event.header, Header::default());
            let id = event.episode_id;
            match event.kind {
                EpisodeEventKind::Started if self.running == Some(id) => {
                    let vehicle_confirmed = self.vehicle_episode == Some(id);
                    let task_confirmed =
                        !self.config.task_confirms || self.task_episode == Some(id);
                    prop_assert!(
                        !(vehicle_confirmed && task_confirmed),
                        "episode {} announced again although the vehicle and the task confirmed it",
                        id
                    );
                }
                EpisodeEventKind::Started => {
                    prop_assert_eq!(self.running, None, "started while one runs");
                    let first = self.last_started.is_none();
                    let later = self.last_started.is_some_and(|l| id > l || id == u64::MAX);
                    prop_assert!(
                        first || later,
                        "episode {} after {:?}",
                        id,
                        self.last_started
                    );
                    prop_assert_eq!(event.outcome, TaskOutcome::Running);
                    self.running = Some(id);
                    self.last_started = Some(id);
                }
                EpisodeEventKind::Ended => {
                    prop_assert_eq!(self.running, Some(id), "ended what did not run");
                    prop_assert_ne!(event.outcome, TaskOutcome::Running);
                    self.running = None;
                }
                EpisodeEventKind::InterventionStarted | EpisodeEventKind::InterventionEnded => {
                    prop_assert_eq!(self.running, Some(id));
                    prop_assert_eq!(self.config.episode_kind, EpisodeKind::Rollout);
                    prop_assert!(matches!(
                        event.cause,
                        InterventionCause::DeadmanRelease | InterventionCause::StickOverride
                    ));
                }
                other => prop_assert!(false, "the arbiter does not send {other:?}"),
            }
        }
        prop_assert_eq!(self.arbiter.episode().map(|e| e.0), self.running);
        prop_assert_eq!(self.running.is_some(), after.in_episode());
        Ok(())
    }
}
