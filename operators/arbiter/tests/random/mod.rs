//! Random worlds for the property tests: configs, inputs and clocks that misbehave (NaN and
//! huge axes, garbage receipt times, time that stands still, jumps or runs backwards).

#![allow(dead_code)] // each test file uses part of it

pub mod model;

use hitl_op_arbiter::{Config, HumanSample, Input, Limits, Peer, PolicySample, SaveAck};
use hitl_schemas::{EpisodeKind, FlightMode, TaskOutcome};
use proptest::prelude::*;

pub const MS: u64 = 1_000_000;
pub const S: u64 = 1_000 * MS;

/// How the clock moves before a step.
#[derive(Debug, Clone, Copy)]
pub enum Clock {
    Forward(u64),
    Back(u64),
    Set(u64),
}

impl Clock {
    pub fn apply(self, now_ns: u64) -> u64 {
        match self {
            Clock::Forward(dt) => now_ns.saturating_add(dt),
            Clock::Back(dt) => now_ns.saturating_sub(dt),
            Clock::Set(t) => t,
        }
    }
}

/// When a sample says it was received, relative to the step's time.
#[derive(Debug, Clone, Copy)]
pub enum Received {
    Now,
    Ago(u64),
    At(u64),
}

impl Received {
    pub fn at(self, now_ns: u64) -> u64 {
        match self {
            Received::Now => now_ns,
            Received::Ago(dt) => now_ns.saturating_sub(dt),
            Received::At(t) => t,
        }
    }
}

/// An input before the step's time is known (receipt times are relative to it).
#[derive(Debug, Clone, Copy)]
pub enum Event {
    Human(HumanSample, Received),
    Policy(PolicySample, Received),
    Vehicle(FlightMode, u64, Received),
    Other(Input),
}

impl Event {
    pub fn input(self, now_ns: u64) -> Input {
        match self {
            Event::Human(sample, received) => Input::Human(HumanSample {
                received_ns: received.at(now_ns),
                ..sample
            }),
            Event::Policy(sample, received) => Input::Policy(PolicySample {
                received_ns: received.at(now_ns),
                ..sample
            }),
            Event::Vehicle(mode, episode_id, received) => Input::Vehicle {
                received_ns: received.at(now_ns),
                mode,
                episode_id,
            },
            Event::Other(input) => input,
        }
    }
}

// Proptest draws plain numbers and these functions decode them: much faster in debug builds
// than nested unions, and every number shrinks towards 0, which decodes to the dullest choice
// (a tick, centred sticks, received now, a 0 ns step).

fn decode_clock((pick, value): (u16, u64)) -> Clock {
    match pick % 1000 {
        0..880 => Clock::Forward(value % (25 * MS)),
        880..980 => Clock::Forward(0),
        980..990 => Clock::Forward(value % (3 * S)),
        990..994 => Clock::Back(value % (2 * S)),
        994..998 => Clock::Forward(value % (u64::MAX / 4)),
        998 => Clock::Set(u64::MAX),
        _ => Clock::Set(0),
    }
}

fn decode_received(pick: u16, value: u64) -> Received {
    match pick % 100 {
        0..96 => Received::Now,
        96..98 => Received::Ago(value % S),
        98 => Received::At(value),
        _ if value & 1 == 0 => Received::At(u64::MAX),
        _ => Received::At(0),
    }
}

/// Mostly 0 or within -1..1 (often near a 0.3 threshold), sometimes NaN, ±inf, huge or any.
fn decode_axis(pick: u16, bits: u32) -> f32 {
    let fraction = f32::from(pick % 100) / 100.0;
    match pick % 1000 {
        0..400 => 0.0,
        400..700 => (f32::from(pick % 1000) - 550.0) / 150.0,
        700..800 => 0.25 + fraction / 10.0,
        800..850 => -0.25 - fraction / 10.0,
        850..870 => f32::NAN,
        870..890 => f32::INFINITY,
        890..910 => f32::NEG_INFINITY,
        910..930 => f32::MAX,
        _ => f32::from_bits(bits),
    }
}

/// Centred sticks three times in five.
fn decode_axes(picks: [u16; 5], bits: u64) -> [f32; 4] {
    if picks[4] % 5 < 3 {
        return [0.0; 4];
    }
    let bits = [
        bits as u32,
        (bits >> 32) as u32,
        (bits >> 16) as u32,
        (bits >> 8) as u32,
    ];
    [0, 1, 2, 3].map(|i| decode_axis(picks[i], bits[i]))
}

/// The raw draws behind one input.
type Raw = (u16, u64, [u16; 5], u16, u16, u64);

fn decode_event((pick, value, axes, flags, received, received_value): Raw) -> Event {
    let received = decode_received(received, received_value);
    let axes = decode_axes(axes, value);
    let peer = [Peer::Human, Peer::Policy, Peer::Vehicle][(value % 3) as usize];
    match pick % 1000 {
        0..250 => Event::Other(Input::Tick),
        250..580 => {
            let sample = HumanSample {
                received_ns: 0,
                stamp_ns: value,
                axes,
                deadman: flags % 4 != 0,
                start: (flags / 4) % 8 == 1,
                end: (flags / 32) % 25 == 1,
                estop: (flags / 800) % 80 == 1 && flags % 3 == 0,
            };
            Event::Human(sample, received)
        }
        580..780 => {
            let sample = PolicySample {
                received_ns: 0,
                axes,
            };
            Event::Policy(sample, received)
        }
        780..900 => {
            use FlightMode::*;
            let modes = [Hover, Hover, Hover, Hover, Hover, Hover, Velocity, Velocity];
            let modes = [
                &modes[..],
                &[Landed, Landed, Landed, TakingOff, Landing, Kill],
            ]
            .concat();
            let mode = modes[(value % 14) as usize];
            Event::Vehicle(mode, (value / 14) % 4, received)
        }
        900..930 => {
            use TaskOutcome::*;
            let outcomes = [Running, Success, Collision, Timeout, TargetLost, Aborted];
            let outcome = outcomes[((value / 4) % 6) as usize];
            Event::Other(Input::Task {
                episode_id: value % 4,
                outcome,
            })
        }
        930..960 => Event::Other(Input::Saved {
            episode_id: value % 4,
        }),
        960..963 => Event::Other(Input::Estop),
        963..985 => Event::Other(Input::EstopReset),
        985..990 => Event::Other(Input::PeerLost(peer)),
        _ => Event::Other(Input::PeerAlive(peer)),
    }
}

pub fn clock() -> impl Strategy<Value = Clock> {
    any::<(u16, u64)>().prop_map(decode_clock)
}

pub fn axes() -> impl Strategy<Value = [f32; 4]> {
    any::<([u16; 5], u64)>().prop_map(|(picks, bits)| decode_axes(picks, bits))
}

pub fn event() -> impl Strategy<Value = Event> {
    any::<Raw>().prop_map(decode_event)
}

pub fn events(max: usize) -> impl Strategy<Value = Vec<(Clock, Event)>> {
    prop::collection::vec((clock(), event()), 1..max)
}

/// A live change (`param set`): any threshold, limits valid or garbage.
pub fn retune() -> impl Strategy<Value = (f32, Limits)> {
    let threshold = prop_oneof![8 => 0.05f32..0.8, 2 => hitl_testkit::hostile_f32()];
    let axis = prop_oneof![8 => 0.0f64..5.0, 2 => hitl_testkit::hostile_f64()];
    (threshold, [axis.clone(), axis.clone(), axis.clone()], axis).prop_map(|(t, v, yaw)| {
        (
            t,
            Limits {
                max_velocity_m_s: v,
                max_yaw_rate_rad_s: yaw,
            },
        )
    })
}

/// Valid limits and realistic timeouts, with now and then a garbage threshold.
pub fn config() -> impl Strategy<Value = Config> {
    let kind = prop_oneof![
        1 => Just(EpisodeKind::Demonstration),
        3 => Just(EpisodeKind::Rollout)
    ];
    let threshold = prop_oneof![8 => 0.05f32..0.8, 2 => hitl_testkit::hostile_f32()];
    let save_ack = prop_oneof![
        (1..20 * S).prop_map(|timeout_ns| SaveAck::Input { timeout_ns }),
        (0..3 * S).prop_map(SaveAck::Delay)
    ];
    let limits = ([0.0f64..5.0, 0.0..5.0, 0.0..5.0], 0.0f64..4.0).prop_map(|(v, yaw)| Limits {
        max_velocity_m_s: v,
        max_yaw_rate_rad_s: yaw,
    });
    let timeouts = (50 * MS..300 * MS, 50 * MS..300 * MS, 100 * MS..S);
    let recover = prop_oneof![6 => 0..S, 1 => Just(0), 1 => Just(u64::MAX)];
    let durations = (0..3 * S, 0..S, prop::option::of(0..S), 0..2 * S, recover);
    let first = prop_oneof![9 => Just(1u64), 1 => Just(u64::MAX - 1)];
    (
        kind,
        timeouts,
        threshold,
        durations,
        save_ack,
        limits,
        first,
        any::<bool>(),
    )
        .prop_map(
            |(
                kind,
                (human, policy, vehicle),
                threshold,
                (land, hold, auto, restart, recover),
                ack,
                l,
                f,
                task_confirms,
            )| {
                Config {
                    episode_kind: kind,
                    human_timeout_ns: human,
                    policy_timeout_ns: policy,
                    vehicle_timeout_ns: vehicle,
                    override_threshold: threshold,
                    failsafe_land_after_ns: land,
                    link_recover_ns: recover,
                    end_hold_ns: hold,
                    auto_start_after_ns: auto,
                    restart_after_ns: restart,
                    task_confirms,
                    save_ack: ack,
                    limits: l,
                    first_episode: f,
                }
            },
        )
}
