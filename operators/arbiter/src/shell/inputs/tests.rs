//! The decoded-message layer under anything a peer could send, fed on into the machine:
//! vectors of 0 to a million axes or action values, NaN, ±inf, `f32::MAX`, subnormals, stamps
//! and episode ids at `u64::MAX`, and a receipt clock that stalls, jumps and runs backwards.
//! (The machine's own properties, over its inputs, are in `tests/invariants.rs`.)

use hitl_schemas::{Chain, ControlSource, EpisodeKind, FlightMode, Header, TaskOutcome};
use proptest::prelude::*;

use super::*;
use crate::{
    machine::{Arbiter as Machine, Peer, Step},
    shell::params::{config, Params, Wired},
};

const MS: u64 = 1_000_000;

fn action(values: Vec<f32>) -> PolicyAction {
    PolicyAction {
        action: values,
        ..PolicyAction::default()
    }
}

#[test]
fn policy_actions_of_three_or_four_finite_values_pass() {
    assert!(policy(&action(vec![0.1, 0.2, 0.3]), 5).is_ok());
    assert!(
        policy(&action(vec![0.1, 0.2, 0.3, 9.0]), 5).is_ok(),
        "clamped, not refused"
    );
    let refused = |values: Vec<f32>| policy(&action(values), 5).unwrap_err().to_string();
    assert_eq!(
        refused(vec![]),
        "0 values (3 or 4: forward, left, [up,] yaw)"
    );
    assert_eq!(
        refused(vec![0.0; 1_000_000]),
        "1000000 values (3 or 4: forward, left, [up,] yaw)"
    );
    assert_eq!(refused(vec![0.1, f32::NAN, 0.3]), "action[1] is NaN");
    let mut big = vec![0.0; 1_000_000];
    big[999_999] = f32::INFINITY;
    assert_eq!(
        refused(big),
        "action[999999] is inf",
        "non-finite named before the length"
    );
}

#[test]
fn an_absurd_human_input_is_dropped_but_its_estop_is_heard() {
    let odd = HumanInput {
        header: Header {
            seq: u64::MAX,
            stamp_ns: u64::MAX,
            ..Default::default()
        },
        axes: vec![f32::NAN; 1_000_000],
        buttons: vec![true; 1_000_000],
        deadman: true,
        estop: false,
        chain: Default::default(),
    };
    assert_eq!(
        human(&odd, 7).unwrap_err().to_string(),
        "axes[0] is NaN",
        "a NaN stick is no centred stick"
    );
    let short = HumanInput {
        axes: vec![0.0; 3],
        deadman: true,
        ..HumanInput::default()
    };
    assert_eq!(
        human(&short, 7).unwrap_err().to_string(),
        "3 axes (4: forward, left, up, yaw)"
    );
    assert!(human(&HumanInput::default(), 7).is_err(), "no axes at all");

    // The same nonsense with the e-stop pressed: heard, sticks centred.
    let Ok(Input::Human(sample)) = human(&HumanInput { estop: true, ..odd }, 7) else {
        panic!("an e-stop must be heard");
    };
    assert_eq!(sample.axes, [0.0; 4], "non-finite sticks read as centred");
    assert!(sample.estop && sample.deadman && sample.start && sample.end);
    assert_eq!((sample.received_ns, sample.stamp_ns), (7, u64::MAX));

    let Ok(Input::Human(fine)) = human(
        &HumanInput {
            axes: vec![0.5, -2.0, 0.0, 0.0],
            ..HumanInput::default()
        },
        7,
    ) else {
        panic!("four finite axes are an input");
    };
    assert_eq!(
        fine.axes,
        [0.5, -2.0, 0.0, 0.0],
        "the machine clamps, not this layer"
    );
}

#[test]
fn only_saves_and_discards_end_the_wait() {
    let event = |kind| EpisodeEvent {
        episode_id: u64::MAX,
        kind,
        ..EpisodeEvent::default()
    };
    let saved = |kind| super::saved(&event(kind));
    assert_eq!(
        saved(EpisodeEventKind::Saved),
        Some(Input::Saved {
            episode_id: u64::MAX
        })
    );
    assert!(saved(EpisodeEventKind::Discarded).is_some());
    assert_eq!(saved(EpisodeEventKind::Started), None);
    assert_eq!(saved(EpisodeEventKind::Ended), None);
}

/// Mostly ordinary, often garbage.
fn decode_value(pick: u8, bits: u32) -> f32 {
    match pick % 20 {
        0..10 => f32::from(pick) / 64.0 - 2.0,
        10 => f32::NAN,
        11 => f32::INFINITY,
        12 => f32::NEG_INFINITY,
        13 => f32::MAX,
        14 => -1e30,
        15 => f32::from_bits(1 + bits % 0x007f_ffff),
        16 => -0.0,
        17 => 0.0,
        _ => f32::from_bits(bits),
    }
}

fn decode_u64(pick: u8, value: u64) -> u64 {
    match pick % 8 {
        0..4 => value % 4,
        4 => u64::MAX,
        5 => 0,
        _ => value,
    }
}

/// 0 to 5 values, or (rarely) a million, the first ones decoded.
fn decode_values(pick: u16, picks: &[(u8, u32)]) -> Vec<f32> {
    let len = match pick % 2000 {
        0 => 1_000_000,
        p => usize::from(p % 6),
    };
    let mut values = vec![0.0; len];
    for (slot, &(pick, bits)) in values.iter_mut().zip(picks) {
        *slot = decode_value(pick, bits);
    }
    values
}

const MODES: [FlightMode; 6] = [
    FlightMode::Landed,
    FlightMode::TakingOff,
    FlightMode::Hover,
    FlightMode::Velocity,
    FlightMode::Landing,
    FlightMode::Kill,
];

const OUTCOMES: [TaskOutcome; 6] = [
    TaskOutcome::Running,
    TaskOutcome::Success,
    TaskOutcome::Collision,
    TaskOutcome::Timeout,
    TaskOutcome::TargetLost,
    TaskOutcome::Aborted,
];

const KINDS: [EpisodeEventKind; 6] = [
    EpisodeEventKind::Started,
    EpisodeEventKind::Ended,
    EpisodeEventKind::Discarded,
    EpisodeEventKind::InterventionStarted,
    EpisodeEventKind::InterventionEnded,
    EpisodeEventKind::Saved,
];

/// A message as the shell would decode it.
#[derive(Debug)]
enum Message {
    Human(HumanInput),
    Policy(PolicyAction),
    Vehicle(VehicleState),
    Task(TaskStatus),
    Saved(EpisodeEvent),
    Link(Peer, bool),
    Tick,
}

type Raw = (u8, u8, u16, u64, u64, Vec<(u8, u32)>);

fn decode_message((kind, pick, len_pick, a, b, values): Raw) -> Message {
    let header = Header {
        seq: decode_u64(pick, a),
        stamp_ns: decode_u64(pick / 8, b),
        ..Default::default()
    };
    let id = decode_u64(pick / 3, a);
    match kind % 16 {
        0..4 => Message::Human(HumanInput {
            header,
            axes: decode_values(len_pick, &values),
            buttons: (0..usize::from(len_pick % 4))
                .map(|i| (a >> i) & 1 == 1)
                .collect(),
            deadman: pick % 4 != 0,
            estop: pick % 64 == 0,
            chain: Default::default(),
        }),
        4..8 => Message::Policy(PolicyAction {
            header,
            action: decode_values(len_pick, &values),
            chain: Chain::starting(decode_u64(pick, b)),
            ..PolicyAction::default()
        }),
        8..11 => Message::Vehicle(VehicleState {
            header,
            mode: MODES[usize::from(pick) % MODES.len()],
            velocity_body_m_s: [f64::NAN, f64::INFINITY, 1e300],
            altitude_m: f64::from(decode_value(pick, 0)),
            battery_fraction: decode_value(pick / 2, 0),
            episode_id: id,
            ..VehicleState::default()
        }),
        11 => Message::Task(TaskStatus {
            header,
            episode_id: id,
            outcome: OUTCOMES[usize::from(pick) % OUTCOMES.len()],
            elapsed_s: f64::from(decode_value(pick, 0)),
            detail: String::new(),
        }),
        12 => Message::Saved(EpisodeEvent {
            header,
            episode_id: id,
            kind: KINDS[usize::from(pick) % KINDS.len()],
            ..EpisodeEvent::default()
        }),
        13 => Message::Link(
            [Peer::Human, Peer::Policy, Peer::Vehicle][usize::from(pick) % 3],
            pick % 2 == 0,
        ),
        _ => Message::Tick,
    }
}

/// The receipt clock before a message: mostly forward a control period or so, sometimes still,
/// back, far ahead, or at either end of time.
fn decode_clock(pick: u8, value: u64, now: u64) -> u64 {
    match pick % 64 {
        0..50 => now.saturating_add(value % (30 * MS)),
        50..55 => now,
        55..59 => now.saturating_sub(value % (3_000 * MS)),
        59..61 => now.saturating_add(value % (10_000 * MS)),
        61 => u64::MAX,
        62 => 0,
        _ => value,
    }
}

fn raw() -> impl Strategy<Value = Vec<((u8, u64), Raw)>> {
    let message = (
        any::<u8>(),
        any::<u8>(),
        any::<u16>(),
        any::<u64>(),
        any::<u64>(),
        prop::collection::vec((any::<u8>(), any::<u32>()), 0..6),
    );
    prop::collection::vec(((any::<u8>(), any::<u64>()), message), 1..150)
}

/// Nothing non-finite, and every velocity within the limits.
fn check_step(step: &Step, params: &Params) -> Result<(), TestCaseError> {
    let [vx, vy, vz] = params.max_velocity_m_s;
    let yaw = params.max_yaw_rate_deg_s.to_radians();
    if let Some(command) = &step.command {
        prop_assert_eq!(hitl_schemas::first_non_finite(command), None);
        let v = command.velocity;
        prop_assert!(v.vx_m_s.abs() <= vx && v.vy_m_s.abs() <= vy && v.vz_m_s.abs() <= vz);
        prop_assert!(v.yaw_rate_rad_s.abs() <= yaw * (1.0 + 1e-12), "{:?}", v);
        if command.source == ControlSource::Policy {
            prop_assert_eq!(command.mode, FlightMode::Velocity);
        }
    }
    if let Some(tick) = &step.tick {
        prop_assert_eq!(hitl_schemas::first_non_finite(tick), None);
    }
    for event in &step.events {
        prop_assert_eq!(hitl_schemas::first_non_finite(event), None);
    }
    Ok(())
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config())]

    /// Any decoded messages, at any receipt times, through the shell's conversion into the
    /// machine: no panic; a policy action is refused exactly when it is not 3 or 4 finite
    /// values; every command, tick and event the machine then sends is finite and every
    /// velocity within the limits.
    #[test]
    fn any_messages_give_finite_commands_within_limits(
        rollout in any::<bool>(),
        start in any::<u64>(),
        messages in raw(),
    ) {
        let params = Params {
            episode_kind: if rollout { EpisodeKind::Rollout } else { EpisodeKind::Demonstration },
            auto_start_s: Some(0.1),
            ..Params::default()
        };
        let mut machine = Machine::new(config(&params, Wired::default()).unwrap(), start);
        let mut now = start;
        for ((clock, dt), raw) in messages {
            now = decode_clock(clock, dt, now);
            let input = match decode_message(raw) {
                Message::Human(h) => {
                    let sane = h.axes.len() == 4 && h.axes.iter().all(|v| v.is_finite());
                    let input = human(&h, now);
                    prop_assert_eq!(input.is_ok(), sane || h.estop, "{:?}", input);
                    input.ok()
                }
                Message::Policy(a) => {
                    let answerable = matches!(a.action.len(), 3 | 4)
                        && a.action.iter().all(|v| v.is_finite());
                    let input = policy(&a, now);
                    prop_assert_eq!(input.is_ok(), answerable, "{:?}", input);
                    if let Ok(Input::Policy(sample)) = &input {
                        prop_assert!(sample.axes.iter().all(|a| (-1.0..=1.0).contains(a)));
                    }
                    input.ok()
                }
                Message::Vehicle(state) => {
                    let finite = state.velocity_body_m_s.iter().all(|v| v.is_finite())
                        && state.altitude_m.is_finite()
                        && state.battery_fraction.is_finite();
                    let input = vehicle(&state, now);
                    prop_assert_eq!(input.is_ok(), finite, "{:?}", input);
                    input.ok()
                }
                Message::Task(status) => Some(task(&status)),
                Message::Saved(event) => saved(&event),
                Message::Link(peer, true) => Some(Input::PeerAlive(peer)),
                Message::Link(peer, false) => Some(Input::PeerLost(peer)),
                Message::Tick => Some(Input::Tick),
            };
            if let Some(input) = input {
                check_step(&machine.step(now, input), &params)?;
            }
        }
    }
}
