//! Which transition a step makes, and what entering the new state does.

use hitl_schemas::{
    ControlSource, EpisodeEvent, EpisodeEventKind, FlightMode, InterventionCause, TaskOutcome,
};

use super::{Arbiter, Episode, Seen};
use crate::machine::output::event;
use crate::machine::{State, Trigger};

impl Arbiter {
    /// The one transition this step makes, if any; the safety rules come first.
    pub(super) fn decide(&self, seen: &Seen) -> Option<(Trigger, State)> {
        use State::*;
        if seen.estop && self.state != EStop {
            return Some((Trigger::Estop, EStop));
        }
        let (human, vehicle) = (self.human_fresh(), self.vehicle_fresh());
        // Where leaving `EStop` or `Failsafe` leads.
        let resume = if self.vehicle_on_ground() {
            Landed
        } else {
            Repositioning
        };
        let pass = |condition: bool, trigger, to| condition.then_some((trigger, to));
        match self.state {
            EStop => {
                // Only a human we hear, not holding the e-stop, resets it; and only with the
                // vehicle down or hovering (one still falling from the e-stop refuses its own
                // reset, so the two would disagree), which means one we hear when airborne.
                let held = self.human.latest().is_some_and(|h| h.estop);
                let hovering =
                    vehicle && matches!(self.vehicle.latest(), Some((FlightMode::Hover, _)));
                let settled = resume == Landed || hovering;
                pass(
                    seen.reset && human && !held && settled,
                    Trigger::EstopReset,
                    resume,
                )
            }
            Landed if !(human && vehicle) => None,
            Landed if self.vehicle_airborne() => {
                Some((Trigger::VehicleAirborneWhileLanded, Repositioning))
            }
            Landed if self.start_pressed => Some((Trigger::StartPressed, TakingOff)),
            Landed => pass(
                !self.experiment_started && self.auto_start_due(),
                Trigger::AutoStart,
                TakingOff,
            ),
            // The human first; then what failed being back long enough: the links after a lost
            // link, the links and the policy after a stale policy. Never to the policy: out of
            // here there is no episode, and the policy flies again only in a new one.
            Failsafe if human && vehicle && self.stick_over() => {
                Some((Trigger::HumanTookOver, resume))
            }
            Failsafe => pass(self.links_restored(), Trigger::LinksRestored, resume),
            _ if !human => Some((Trigger::HumanStale, Failsafe)),
            _ if !vehicle => Some((Trigger::VehicleStale, Failsafe)),
            TakingOff => {
                let hovering = matches!(
                    self.vehicle.latest(),
                    Some((FlightMode::Hover | FlightMode::Velocity, _))
                );
                let to = if self.pending_start {
                    self.start_target()
                } else {
                    Repositioning
                };
                pass(hovering, Trigger::Airborne, to)
            }
            Manual if seen.task_end.is_some() => Some((Trigger::TaskEnded, EpisodeEnd)),
            Manual if self.end_pressed => Some((Trigger::EndPressed, EpisodeEnd)),
            Manual => pass(self.may_hand_back(), Trigger::DeadmanHeld, Autonomous),
            Autonomous if !self.deadman_held() => Some((Trigger::DeadmanReleased, Manual)),
            Autonomous if self.stick_over() => Some((Trigger::StickOverride, Manual)),
            Autonomous if !self.policy_fresh() => Some((Trigger::PolicyStale, Failsafe)),
            Autonomous if seen.task_end.is_some() => Some((Trigger::TaskEnded, EpisodeEnd)),
            Autonomous => pass(self.end_pressed, Trigger::EndPressed, EpisodeEnd),
            EpisodeEnd if self.stick_over() => Some((Trigger::StickOverride, Repositioning)),
            EpisodeEnd => pass(
                self.elapsed_ns() >= self.config.end_hold_ns,
                Trigger::EndHoldElapsed,
                Repositioning,
            ),
            Repositioning => {
                let trigger = if self.start_pressed {
                    Trigger::StartPressed
                } else if self.auto_start_due() {
                    Trigger::AutoStart
                } else {
                    return None;
                };
                if self.saved() {
                    Some((trigger, self.start_target()))
                } else {
                    Some((Trigger::NotSaved, Sleep))
                }
            }
            Sleep if self.saved() => Some((Trigger::Saved, TakingOff)),
            Sleep => pass(self.save_timed_out(), Trigger::SaveTimedOut, TakingOff),
        }
    }

    pub(super) fn enter(
        &mut self,
        trigger: Trigger,
        to: State,
        seen: &Seen,
        events: &mut Vec<EpisodeEvent>,
    ) {
        let from = self.state;
        let now = self.clock_ns;
        if from.in_episode() && !to.in_episode() {
            let outcome = match trigger {
                Trigger::TaskEnded => seen.task_end.unwrap_or(TaskOutcome::Aborted),
                _ => TaskOutcome::Aborted,
            };
            let cause = match trigger {
                Trigger::PolicyStale => InterventionCause::PolicyStale,
                _ => InterventionCause::None,
            };
            if let Some(e) = self.episode.take() {
                events.push(event(e.id, EpisodeEventKind::Ended, e.kind, outcome, cause));
                self.unsaved = Some((e.id, now));
            }
        }
        if !from.in_episode() && to.in_episode() {
            let (id, kind) = (self.next_episode, self.config.episode_kind);
            self.next_episode = id.saturating_add(1);
            self.episode = Some(Episode {
                id,
                kind,
                started_sent_ns: now,
                armed: true,
                intervention: None,
            });
            events.push(event(
                id,
                EpisodeEventKind::Started,
                kind,
                TaskOutcome::Running,
                InterventionCause::None,
            ));
        }
        // A rollout's takeovers and handbacks after the policy has flown.
        if let Some(e) = self.episode.as_mut() {
            let running = TaskOutcome::Running;
            match (from, to) {
                (State::Autonomous, State::Manual) => {
                    let cause = if trigger == Trigger::StickOverride {
                        e.armed = false;
                        InterventionCause::StickOverride
                    } else {
                        InterventionCause::DeadmanRelease
                    };
                    e.intervention = Some(cause);
                    let started = EpisodeEventKind::InterventionStarted;
                    events.push(event(e.id, started, e.kind, running, cause));
                }
                (State::Manual, State::Autonomous) => {
                    if let Some(cause) = e.intervention.take() {
                        let ended = EpisodeEventKind::InterventionEnded;
                        events.push(event(e.id, ended, e.kind, running, cause));
                    }
                }
                _ => {}
            }
        }
        if trigger == Trigger::SaveTimedOut {
            // Given up on: the next episode does not wait for this one again.
            self.unsaved = None;
        }
        match to {
            State::TakingOff if trigger == Trigger::StartPressed => {
                self.takeoff_source = ControlSource::Human;
            }
            State::TakingOff => self.takeoff_source = ControlSource::Script,
            State::Sleep => self.pending_start = true,
            _ => self.pending_start = false,
        }
        if from == State::Landed {
            self.experiment_started = true;
        }
        self.failsafe_cause = (to == State::Failsafe).then_some(trigger);
        self.state = to;
        self.entered_ns = now;
    }
}
