//! Decoded messages as machine inputs, pure: what the shell feeds the machine for each message
//! a peer sends, received at `received_ns` (the operator's own clock, never the sender's).
//!
//! Peers may send anything well-typed. The machine copes with any number (axes are sanitised,
//! times saturate), so most messages pass as they are: stamps are only passed on,
//! extra buttons are not read. An absurd human input — not four axes, or one not finite — is
//! dropped ([`RefusedHuman`]): a controller that sends such things is broken, and its input
//! going stale puts the vehicle in Failsafe, where a NaN read as "centred" would let the policy
//! fly on under a deadman nobody may be holding. Its e-stop is heard all the same: an e-stop
//! only ever makes the vehicle safer. A policy action the machine cannot turn into axes is
//! dropped with the reason ([`RefusedAction`]). The shell counts both.

use std::fmt;

use hitl_schemas::{
    EpisodeEvent, EpisodeEventKind, HumanInput, PolicyAction, TaskStatus, VehicleState,
};

use crate::machine::{policy_axes, HumanSample, Input, PolicySample};

/// Why a policy action is no input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RefusedAction {
    /// Not 3 (forward, left, yaw) or 4 (forward, left, up, yaw) values.
    Length(usize),
    NotFinite {
        index: usize,
        value: f32,
    },
}

impl fmt::Display for RefusedAction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            RefusedAction::Length(len) => {
                write!(f, "{len} values (3 or 4: forward, left, [up,] yaw)")
            }
            RefusedAction::NotFinite { index, value } => {
                write!(f, "action[{index}] is {value}")
            }
        }
    }
}

/// Why a human input is no input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RefusedHuman {
    /// Not one value per [`HumanInput::AXES`].
    Axes(usize),
    NotFinite {
        index: usize,
        value: f32,
    },
}

impl fmt::Display for RefusedHuman {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            RefusedHuman::Axes(len) => write!(
                f,
                "{len} axes ({}: {})",
                HumanInput::AXES.len(),
                HumanInput::AXES.join(", ")
            ),
            RefusedHuman::NotFinite { index, value } => write!(f, "axes[{index}] is {value}"),
        }
    }
}

pub fn human(input: &HumanInput, received_ns: u64) -> Result<Input, RefusedHuman> {
    if !input.estop {
        if let Some((index, &value)) = input.axes.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(RefusedHuman::NotFinite { index, value });
        }
        if input.axes.len() != HumanInput::AXES.len() {
            return Err(RefusedHuman::Axes(input.axes.len()));
        }
    }
    Ok(Input::Human(HumanSample::from_input(input, received_ns)))
}

pub fn policy(action: &PolicyAction, received_ns: u64) -> Result<Input, RefusedAction> {
    let values = &action.action;
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(RefusedAction::NotFinite { index, value });
    }
    let axes = policy_axes(values).ok_or(RefusedAction::Length(values.len()))?;
    Ok(Input::Policy(PolicySample { received_ns, axes }))
}

/// A vehicle state with a non-finite value is no state: a vehicle that reports NaN is broken,
/// and what it says about its mode and episode cannot be trusted either (its state going stale
/// puts the vehicle in failsafe). The field at fault is the error.
pub fn vehicle(state: &VehicleState, received_ns: u64) -> Result<Input, &'static str> {
    let [vx, vy, vz] = state.velocity_body_m_s;
    let values = [
        ("velocity_body_m_s[0]", vx),
        ("velocity_body_m_s[1]", vy),
        ("velocity_body_m_s[2]", vz),
        ("altitude_m", state.altitude_m),
        ("battery_fraction", f64::from(state.battery_fraction)),
    ];
    if let Some(&(field, _)) = values.iter().find(|(_, v)| !v.is_finite()) {
        return Err(field);
    }
    Ok(Input::Vehicle {
        received_ns,
        mode: state.mode,
        episode_id: state.episode_id,
    })
}

pub fn task(status: &TaskStatus) -> Input {
    Input::Task {
        episode_id: status.episode_id,
        outcome: status.outcome,
    }
}

/// The recorder's acknowledgement; a discarded episode has nothing left to save, so the wait
/// for it is over too. Other kinds say nothing to the arbiter.
pub fn saved(event: &EpisodeEvent) -> Option<Input> {
    matches!(
        event.kind,
        EpisodeEventKind::Saved | EpisodeEventKind::Discarded
    )
    .then_some(Input::Saved {
        episode_id: event.episode_id,
    })
}

#[cfg(test)]
mod tests;
