//! The arbiter's state machine (DESIGN §6, the thesis's RolloutRunner, §3.2.2): pure and
//! deterministic. Fed inputs and the time, it says what the vehicle is to do, who decided it,
//! and what happened to the episode. No I/O, no clock: time is the `now_ns` of each step
//! (see [`CLOCK_SLACK_NS`] for a clock that steps back).
//!
//! Every state change is a row of [`TRANSITIONS`]; `docs/arbiter.md` has the same table and a
//! test keeps the two equal.

mod arbiter;
mod config;
mod input;
mod output;

pub use arbiter::{Arbiter, Step, CLOCK_SLACK_NS};
pub use config::{Config, Limits, SaveAck};
pub use input::{policy_axes, HumanSample, Input, Peer, PolicySample};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Where the experiment is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum State {
    /// On the ground, waiting for the start.
    Landed,
    /// Asked the vehicle to take off; waiting for it to hover.
    TakingOff,
    /// An episode runs and the human flies (zero sticks = hover).
    Manual,
    /// A rollout runs and the policy flies, while the deadman is held.
    Autonomous,
    /// The episode just ended: hover for `end_hold_ns`.
    EpisodeEnd,
    /// Between episodes: the human moves the vehicle to the next start.
    Repositioning,
    /// Landed while the last episode's data is being saved; takes off again once it is.
    Sleep,
    /// A link went quiet or the policy went stale: hover, then land, until the human takes over
    /// — or until what failed is back for `link_recover_ns` (both links after a lost link; both
    /// links and the policy after a stale policy).
    Failsafe,
    /// Emergency stop: land. Only an explicit reset leaves it.
    EStop,
}

impl State {
    pub const ALL: [State; 9] = [
        State::Landed,
        State::TakingOff,
        State::Manual,
        State::Autonomous,
        State::EpisodeEnd,
        State::Repositioning,
        State::Sleep,
        State::Failsafe,
        State::EStop,
    ];

    /// The snake_case name used in `ControlTick::state`, logs and `docs/arbiter.md`.
    pub fn name(self) -> &'static str {
        match self {
            State::Landed => "landed",
            State::TakingOff => "taking_off",
            State::Manual => "manual",
            State::Autonomous => "autonomous",
            State::EpisodeEnd => "episode_end",
            State::Repositioning => "repositioning",
            State::Sleep => "sleep",
            State::Failsafe => "failsafe",
            State::EStop => "e_stop",
        }
    }

    /// An episode runs in this state.
    pub fn in_episode(self) -> bool {
        matches!(self, State::Manual | State::Autonomous)
    }
}

/// Why a transition happens.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Trigger {
    /// The human pressed the start button.
    StartPressed,
    /// `auto_start_after_ns` elapsed (scripted flows).
    AutoStart,
    /// The vehicle reports hovering or flying.
    Airborne,
    /// The vehicle reports being in the air while the arbiter thought it landed: adopt it.
    VehicleAirborneWhileLanded,
    /// Deadman held, sticks centred, policy fresh, handback armed.
    DeadmanHeld,
    DeadmanReleased,
    /// A stick past `override_threshold`.
    StickOverride,
    /// The policy's output is older than `policy_timeout_ns`, or its peer is lost.
    PolicyStale,
    /// The task says the episode is over.
    TaskEnded,
    /// The human pressed the end button.
    EndPressed,
    EndHoldElapsed,
    /// The next episode may not start: the last one's data is not saved yet.
    NotSaved,
    /// The last episode's data is saved.
    Saved,
    /// The last episode's acknowledgement did not come within `save_timeout_s`.
    SaveTimedOut,
    /// No human input for `human_timeout_ns`, or the human's peer is lost.
    HumanStale,
    /// No vehicle state for `vehicle_timeout_ns`, or the vehicle's peer is lost.
    VehicleStale,
    /// A stick past the threshold with both links fresh: the human leaves the failsafe.
    HumanTookOver,
    /// What made the failsafe is back: after `HumanStale` or `VehicleStale`, the human and the
    /// vehicle have both been fresh without a break for `link_recover_ns` since; after
    /// `PolicyStale`, the human, the vehicle and the policy all have.
    LinksRestored,
    Estop,
    EstopReset,
}

impl Trigger {
    pub const ALL: [Trigger; 20] = [
        Trigger::StartPressed,
        Trigger::AutoStart,
        Trigger::Airborne,
        Trigger::VehicleAirborneWhileLanded,
        Trigger::DeadmanHeld,
        Trigger::DeadmanReleased,
        Trigger::StickOverride,
        Trigger::PolicyStale,
        Trigger::TaskEnded,
        Trigger::EndPressed,
        Trigger::EndHoldElapsed,
        Trigger::NotSaved,
        Trigger::Saved,
        Trigger::SaveTimedOut,
        Trigger::HumanStale,
        Trigger::VehicleStale,
        Trigger::HumanTookOver,
        Trigger::LinksRestored,
        Trigger::Estop,
        Trigger::EstopReset,
    ];

    /// The snake_case name used in logs and `docs/arbiter.md`.
    pub fn name(self) -> &'static str {
        match self {
            Trigger::StartPressed => "start_pressed",
            Trigger::AutoStart => "auto_start",
            Trigger::Airborne => "airborne",
            Trigger::VehicleAirborneWhileLanded => "vehicle_airborne_while_landed",
            Trigger::DeadmanHeld => "deadman_held",
            Trigger::DeadmanReleased => "deadman_released",
            Trigger::StickOverride => "stick_override",
            Trigger::PolicyStale => "policy_stale",
            Trigger::TaskEnded => "task_ended",
            Trigger::EndPressed => "end_pressed",
            Trigger::EndHoldElapsed => "end_hold_elapsed",
            Trigger::NotSaved => "not_saved",
            Trigger::Saved => "saved",
            Trigger::SaveTimedOut => "save_timed_out",
            Trigger::HumanStale => "human_stale",
            Trigger::VehicleStale => "vehicle_stale",
            Trigger::HumanTookOver => "human_took_over",
            Trigger::LinksRestored => "links_restored",
            Trigger::Estop => "estop",
            Trigger::EstopReset => "estop_reset",
        }
    }
}

/// Every transition the machine can make: `(from, trigger, to)`. `docs/arbiter.md` lists the
/// same rows (a test checks both ways).
pub const TRANSITIONS: &[(State, Trigger, State)] = {
    use State::*;
    use Trigger::*;
    &[
        (Landed, StartPressed, TakingOff),
        (Landed, AutoStart, TakingOff),
        (Landed, VehicleAirborneWhileLanded, Repositioning),
        (Landed, Estop, EStop),
        (TakingOff, Airborne, Repositioning),
        (TakingOff, Airborne, Manual),
        (TakingOff, Airborne, Autonomous),
        (TakingOff, HumanStale, Failsafe),
        (TakingOff, VehicleStale, Failsafe),
        (TakingOff, Estop, EStop),
        (Manual, DeadmanHeld, Autonomous),
        (Manual, TaskEnded, EpisodeEnd),
        (Manual, EndPressed, EpisodeEnd),
        (Manual, HumanStale, Failsafe),
        (Manual, VehicleStale, Failsafe),
        (Manual, Estop, EStop),
        (Autonomous, DeadmanReleased, Manual),
        (Autonomous, StickOverride, Manual),
        (Autonomous, PolicyStale, Failsafe),
        (Autonomous, TaskEnded, EpisodeEnd),
        (Autonomous, EndPressed, EpisodeEnd),
        (Autonomous, HumanStale, Failsafe),
        (Autonomous, VehicleStale, Failsafe),
        (Autonomous, Estop, EStop),
        (EpisodeEnd, EndHoldElapsed, Repositioning),
        (EpisodeEnd, StickOverride, Repositioning),
        (EpisodeEnd, HumanStale, Failsafe),
        (EpisodeEnd, VehicleStale, Failsafe),
        (EpisodeEnd, Estop, EStop),
        (Repositioning, StartPressed, Manual),
        (Repositioning, StartPressed, Autonomous),
        (Repositioning, AutoStart, Manual),
        (Repositioning, AutoStart, Autonomous),
        (Repositioning, NotSaved, Sleep),
        (Repositioning, HumanStale, Failsafe),
        (Repositioning, VehicleStale, Failsafe),
        (Repositioning, Estop, EStop),
        (Sleep, Saved, TakingOff),
        (Sleep, SaveTimedOut, TakingOff),
        (Sleep, HumanStale, Failsafe),
        (Sleep, VehicleStale, Failsafe),
        (Sleep, Estop, EStop),
        (Failsafe, HumanTookOver, Repositioning),
        (Failsafe, HumanTookOver, Landed),
        (Failsafe, LinksRestored, Repositioning),
        (Failsafe, LinksRestored, Landed),
        (Failsafe, Estop, EStop),
        (EStop, EstopReset, Landed),
        (EStop, EstopReset, Repositioning),
    ]
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_snake_case() {
        let states: Vec<_> = State::ALL.iter().map(|s| s.name()).collect();
        let triggers: Vec<_> = Trigger::ALL.iter().map(|t| t.name()).collect();
        for names in [&states, &triggers] {
            for (i, name) in names.iter().enumerate() {
                assert!(name.chars().all(|c| c.is_ascii_lowercase() || c == '_'));
                assert!(!names[..i].contains(name), "{name} twice");
            }
        }
    }

    #[test]
    fn every_state_and_trigger_is_in_the_table() {
        for state in State::ALL {
            assert!(TRANSITIONS
                .iter()
                .any(|(f, _, t)| *f == state || *t == state));
        }
        for trigger in Trigger::ALL {
            assert!(TRANSITIONS.iter().any(|(_, t, _)| *t == trigger));
        }
        for (i, row) in TRANSITIONS.iter().enumerate() {
            assert!(!TRANSITIONS[..i].contains(row), "{row:?} twice");
            assert_ne!(row.0, row.2, "{row:?} is no transition");
        }
    }
}
