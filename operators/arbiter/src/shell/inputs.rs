//! Decoded messages as machine inputs, pure: what the shell feeds the machine for each message
//! a peer sends, received at `received_ns` (the operator's own clock, never the sender's).
//!
//! Peers may send anything well-typed. The machine copes with any number (axes are sanitised,
//! times saturate), so most messages pass as they are: stamps and traces are only passed on,
//! extra axes and buttons are not read. A human input is never dropped, however odd — its
//! e-stop and deadman must be heard; a non-finite stick reads as centred. A policy action the
//! machine cannot turn into axes is dropped with the reason ([`RefusedAction`]), which the shell
//! counts.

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

pub fn human(input: &HumanInput, received_ns: u64) -> Input {
    Input::Human(HumanSample::from_input(input, received_ns))
}

pub fn policy(action: &PolicyAction, received_ns: u64) -> Result<Input, RefusedAction> {
    let values = &action.action;
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(RefusedAction::NotFinite { index, value });
    }
    let axes = policy_axes(values).ok_or(RefusedAction::Length(values.len()))?;
    Ok(Input::Policy(PolicySample {
        received_ns,
        axes,
        trace: action.trace,
    }))
}

pub fn vehicle(state: &VehicleState, received_ns: u64) -> Input {
    Input::Vehicle {
        received_ns,
        mode: state.mode,
        episode_id: state.episode_id,
    }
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
