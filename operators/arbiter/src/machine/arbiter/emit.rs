//! What a step sends: the command, the control tick, re-sent `Started` events.

use hitl_schemas::{
    ControlSource, ControlTick, EpisodeEvent, EpisodeEventKind, FlightMode, InterventionCause,
    TaskOutcome, VehicleCommand, Velocity,
};

use super::Arbiter;
use crate::machine::output::{command, event, velocity};
use crate::machine::State;

impl Arbiter {
    /// Announce the running episode again while the vehicle reports another (it has not reset
    /// for it) or, where a task judges, while the task has not reported on it (it has not heard
    /// the start).
    pub(super) fn resend_started(&mut self, events: &mut Vec<EpisodeEvent>) {
        let now = self.clock_ns;
        let vehicle_episode = self.vehicle.latest().map(|(_, id)| id);
        let (task_confirms, task_episode) = (self.config.task_confirms, self.task_episode);
        let every = self.config.restart_after_ns.max(1);
        let Some(e) = self.episode.as_mut() else {
            return;
        };
        let confirmed =
            vehicle_episode == Some(e.id) && (!task_confirms || task_episode == Some(e.id));
        if !confirmed && now.saturating_sub(e.started_sent_ns) >= every {
            e.started_sent_ns = now;
            events.push(event(
                e.id,
                EpisodeEventKind::Started,
                e.kind,
                TaskOutcome::Running,
                InterventionCause::None,
            ));
        }
    }

    pub(super) fn command(&self) -> VehicleCommand {
        use ControlSource as Source;
        use FlightMode as Mode;
        let zero = Velocity::default();
        match self.state {
            State::Landed => command(Mode::Landed, zero, Source::Script),
            State::TakingOff => command(Mode::TakingOff, zero, self.takeoff_source),
            State::Manual | State::Repositioning => {
                command(Mode::Velocity, self.human_velocity(), Source::Human)
            }
            State::Autonomous => match self.policy_velocity() {
                Some(v) if self.deadman_held() => command(Mode::Velocity, v, Source::Policy),
                // Unreachable by construction (`decide` leaves Autonomous first); kept so a
                // mistake there can never let the policy fly.
                _ => {
                    tracing::error!("autonomous without a fresh policy and deadman: human flies");
                    command(Mode::Velocity, self.human_velocity(), Source::Human)
                }
            },
            State::EpisodeEnd => command(Mode::Hover, zero, Source::Script),
            State::Sleep => command(Mode::Landing, zero, Source::Script),
            State::Failsafe if self.elapsed_ns() >= self.config.failsafe_land_after_ns => {
                command(Mode::Landing, zero, Source::Failsafe)
            }
            State::Failsafe => command(Mode::Hover, zero, Source::Failsafe),
            State::EStop => command(Mode::Landing, zero, Source::Estop),
        }
    }

    pub(super) fn control_tick(&self, command: &VehicleCommand) -> ControlTick {
        let human = self.human.latest();
        let policy_command = self.policy_velocity();
        let intervention = self.episode.and_then(|e| e.intervention);
        ControlTick {
            header: Default::default(),
            tick_id: self.tick_id,
            state: self.state.name().to_string(),
            episode_id: self.episode.map_or(0, |e| e.id),
            source: command.source,
            deadman: human.is_some_and(|h| h.deadman),
            human_command: human
                .map_or_else(Velocity::default, |h| velocity(h.axes, &self.config.limits)),
            policy_command,
            executed_command: command.velocity,
            intervention: intervention.is_some(),
            intervention_cause: intervention.unwrap_or(InterventionCause::None),
            episode_kind: self.episode.map(|e| e.kind),
            human_stamp_ns: human.map_or(0, |h| h.stamp_ns),
            human_received_ns: human.map_or(0, |h| h.received_ns),
            // The shell's: what the SDK sent the command with.
            command_seq: 0,
            command_chain: Default::default(),
        }
    }

    pub(super) fn policy_velocity(&self) -> Option<Velocity> {
        let policy = self.policy.latest().filter(|_| self.policy_fresh())?;
        Some(velocity(policy.axes, &self.config.limits))
    }

    pub(super) fn human_velocity(&self) -> Velocity {
        match self.human.latest() {
            Some(h) if self.human_fresh() => velocity(h.axes, &self.config.limits),
            _ => Velocity::default(),
        }
    }
}
