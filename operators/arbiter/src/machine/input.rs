//! What the arbiter is fed. Everything from a peer may be garbage: axes are sanitised here and
//! times are only ever compared with saturating arithmetic.

use hitl_schemas::{FlightMode, HumanInput, TaskOutcome};

/// A peer whose link the shell watches (liveliness).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Peer {
    Human,
    Policy,
    Vehicle,
}

impl Peer {
    pub fn name(self) -> &'static str {
        match self {
            Peer::Human => "human",
            Peer::Policy => "policy",
            Peer::Vehicle => "vehicle",
        }
    }
}

/// One human input as the arbiter sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanSample {
    /// When the shell received it.
    pub received_ns: u64,
    /// The input's own stamp (only passed on, in `ControlTick::human_stamp_ns`).
    pub stamp_ns: u64,
    /// Forward, left, up, yaw (counter-clockwise), in -1..1.
    pub axes: [f32; 4],
    pub deadman: bool,
    pub estop: bool,
    /// The start button is down now (the machine detects the press).
    pub start: bool,
    /// The end button is down now.
    pub end: bool,
}

impl HumanSample {
    /// The sample for a `HumanInput` received at `received_ns`.
    pub fn from_input(input: &HumanInput, received_ns: u64) -> HumanSample {
        HumanSample {
            received_ns,
            stamp_ns: input.header.stamp_ns,
            axes: [
                input.axis(HumanInput::FORWARD),
                input.axis(HumanInput::LEFT),
                input.axis(HumanInput::UP),
                input.axis(HumanInput::YAW),
            ],
            deadman: input.deadman,
            estop: input.estop,
            start: input.button(HumanInput::START_EPISODE),
            end: input.button(HumanInput::END_EPISODE),
        }
    }
}

/// One policy output, already in axes (see [`policy_axes`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolicySample {
    pub received_ns: u64,
    /// Forward, left, up, yaw, in -1..1.
    pub axes: [f32; 4],
}

/// A policy action as axes: 3 values are forward, left, yaw (up 0); 4 are forward, left, up,
/// yaw. Any other length, or any non-finite value, is no action. Values are clamped to -1..1.
pub fn policy_axes(action: &[f32]) -> Option<[f32; 4]> {
    if action.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let axes = match *action {
        [forward, left, yaw] => [forward, left, 0.0, yaw],
        [forward, left, up, yaw] => [forward, left, up, yaw],
        _ => return None,
    };
    Some(axes.map(|a| a.clamp(-1.0, 1.0)))
}

/// Non-finite → 0, then clamped to -1..1.
pub(crate) fn sanitise_axes(axes: [f32; 4]) -> [f32; 4] {
    axes.map(|a| {
        if a.is_finite() {
            a.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    })
}

/// One thing that happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    Human(HumanSample),
    Policy(PolicySample),
    /// The task's verdict on an episode.
    Task {
        episode_id: u64,
        outcome: TaskOutcome,
    },
    /// The vehicle's state: its flight mode and the episode it was last reset for.
    Vehicle {
        received_ns: u64,
        mode: FlightMode,
        episode_id: u64,
    },
    /// The recorder has this episode's data on disk.
    Saved {
        episode_id: u64,
    },
    /// An e-stop from anywhere but the human's controller (which sets `HumanSample::estop`).
    Estop,
    /// Leave `EStop` (ignored while the human holds the e-stop or is not heard from).
    EstopReset,
    /// The shell lost the peer's link: treat it as stale until it is alive again.
    PeerLost(Peer),
    /// The peer's link is back (its data still has to be fresh).
    PeerAlive(Peer),
    /// The control timer: every tick gives a command and a `ControlTick`.
    Tick,
}

#[cfg(test)]
mod tests {
    use hitl_schemas::Header;

    use super::*;

    #[test]
    fn actions_of_three_or_four() {
        assert_eq!(
            policy_axes(&[0.5, -2.0, 0.25]),
            Some([0.5, -1.0, 0.0, 0.25])
        );
        assert_eq!(
            policy_axes(&[0.1, 0.2, 0.3, 9.0]),
            Some([0.1, 0.2, 0.3, 1.0])
        );
        assert_eq!(policy_axes(&[0.1, 0.2]), None);
        assert_eq!(policy_axes(&[0.0; 5]), None);
        assert_eq!(policy_axes(&[]), None);
        assert_eq!(policy_axes(&[0.1, f32::NAN, 0.3]), None);
        assert_eq!(policy_axes(&[0.1, 0.2, 0.3, f32::INFINITY]), None);
    }

    #[test]
    fn axes_sanitised() {
        let axes = sanitise_axes([f32::NAN, f32::NEG_INFINITY, 3.0e38, -0.5]);
        assert_eq!(axes, [0.0, 0.0, 1.0, -0.5]);
    }

    #[test]
    fn sample_from_input() {
        let input = HumanInput {
            header: Header {
                seq: 3,
                stamp_ns: 77,
                ..Default::default()
            },
            axes: vec![0.1, f32::NAN, 0.3],
            buttons: vec![false, true],
            deadman: true,
            estop: false,
            chain: Default::default(),
        };
        let sample = HumanSample::from_input(&input, 99);
        assert_eq!(sample.axes, [0.1, 0.0, 0.3, 0.0]);
        assert_eq!((sample.stamp_ns, sample.received_ns), (77, 99));
        assert!(sample.deadman && !sample.start && sample.end && !sample.estop);
    }
}
