//! The conditions transitions and commands are decided on.

use hitl_schemas::{EpisodeKind, FlightMode};

use super::Arbiter;
use crate::machine::{SaveAck, State, Trigger};

impl Arbiter {
    pub(super) fn elapsed_ns(&self) -> u64 {
        self.clock_ns.saturating_sub(self.entered_ns)
    }

    pub(super) fn human_fresh(&self) -> bool {
        let timeout = self.config.human_timeout_ns;
        self.human
            .age_ns(self.clock_ns)
            .is_some_and(|a| a < timeout)
    }

    pub(super) fn vehicle_fresh(&self) -> bool {
        let timeout = self.config.vehicle_timeout_ns;
        self.vehicle
            .age_ns(self.clock_ns)
            .is_some_and(|a| a < timeout)
    }

    pub(super) fn policy_fresh(&self) -> bool {
        let timeout = self.config.policy_timeout_ns;
        self.policy
            .age_ns(self.clock_ns)
            .is_some_and(|a| a <= timeout)
    }

    pub(super) fn links_fresh(&self) -> bool {
        self.human_fresh() && self.vehicle_fresh()
    }

    /// What made the failsafe is back, without a break, for `link_recover_ns`: after a stale
    /// link, the human and the vehicle (the policy does not matter); after a stale policy, the
    /// human, the vehicle and the policy. (Entering it that way found a link, or the policy,
    /// stale, so the streak that decides began after the failsafe did.)
    pub(super) fn links_restored(&self) -> bool {
        // Since when everything that must be back has been, without a break.
        let since = match self.failsafe_cause {
            Some(Trigger::HumanStale | Trigger::VehicleStale) => self.links_fresh_since,
            Some(Trigger::PolicyStale) => self
                .links_fresh_since
                .zip(self.policy_fresh_since)
                .map(|(links, policy)| links.max(policy)),
            _ => None,
        };
        let recover = self.config.link_recover_ns;
        since.is_some_and(|since| self.clock_ns.saturating_sub(since) >= recover)
    }

    /// A fresh human holds the deadman now.
    pub(super) fn deadman_held(&self) -> bool {
        self.human_fresh() && self.human.latest().is_some_and(|h| h.deadman)
    }

    /// A fresh human deflects some stick past the threshold.
    pub(super) fn stick_over(&self) -> bool {
        let threshold = self.config.override_threshold;
        self.human_fresh()
            && self
                .human
                .latest()
                .is_some_and(|h| h.axes.iter().any(|a| a.abs() > threshold))
    }

    /// Everything the policy needs to fly: a fresh human holding the deadman with centred
    /// sticks, and a fresh policy output.
    pub(super) fn policy_may_fly(&self) -> bool {
        self.deadman_held() && !self.stick_over() && self.policy_fresh()
    }

    pub(super) fn may_hand_back(&self) -> bool {
        let rollout = self.config.episode_kind == EpisodeKind::Rollout;
        rollout && self.episode.is_some_and(|e| e.armed) && self.policy_may_fly()
    }

    /// Where a new episode starts.
    pub(super) fn start_target(&self) -> State {
        if self.config.episode_kind == EpisodeKind::Rollout && self.policy_may_fly() {
            State::Autonomous
        } else {
            State::Manual
        }
    }

    pub(super) fn auto_start_due(&self) -> bool {
        let elapsed = self.elapsed_ns();
        self.config
            .auto_start_after_ns
            .is_some_and(|d| elapsed >= d)
    }

    pub(super) fn saved(&self) -> bool {
        match (self.unsaved, self.config.save_ack) {
            (None, _) => true,
            (Some((_, ended)), SaveAck::Delay(d)) => self.clock_ns.saturating_sub(ended) >= d,
            (Some(_), SaveAck::Input { .. }) => false,
        }
    }

    /// The acknowledgement did not come within its timeout.
    pub(super) fn save_timed_out(&self) -> bool {
        match (self.unsaved, self.config.save_ack) {
            (Some((_, ended)), SaveAck::Input { timeout_ns }) => {
                self.clock_ns.saturating_sub(ended) >= timeout_ns
            }
            _ => false,
        }
    }

    pub(super) fn vehicle_airborne(&self) -> bool {
        matches!(
            self.vehicle.latest(),
            Some((
                FlightMode::TakingOff | FlightMode::Hover | FlightMode::Velocity,
                _
            ))
        )
    }

    /// The vehicle last said it is down (or never said anything).
    pub(super) fn vehicle_on_ground(&self) -> bool {
        matches!(
            self.vehicle.latest(),
            None | Some((FlightMode::Landed | FlightMode::Kill, _))
        )
    }
}
