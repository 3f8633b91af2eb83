//! Whatever arrives, in any order and at any time — poses, targets and obstacles with NaN, ±inf,
//! 1e300 and subnormal coordinates, zero and unnormalised quaternions, stamps at 0 and
//! `u64::MAX`, bursts of thousands of poses between ticks, episode events of every kind, the
//! clock going back or jumping to either end — the pilot never panics, every `HumanInput` it
//! gives is finite with quantised sticks, and only absurd poses are refused.

use hitl_schemas::{first_non_finite, EpisodeEventKind, Header};
use hitl_testkit::{edge_u64, hostile_f64};
use proptest::prelude::*;

use super::*;
use crate::Params;

#[derive(Debug, Clone)]
enum Input {
    Episode(EpisodeEvent),
    /// Poses arriving now, stamped this long before now (ns; negative: ahead), or at a stamp.
    Poses(Vec<(Stamp, Pose)>),
    Target(Pose),
    Obstacle(Pose),
    Tick,
}

#[derive(Debug, Clone, Copy)]
enum Stamp {
    Ago(i64),
    At(u64),
}

/// A coordinate or a quaternion's component: sane 8 times in 18.
fn coordinate() -> BoxedStrategy<f64> {
    prop_oneof![8 => -10.0..10.0f64, 10 => hostile_f64()].boxed()
}

/// Mostly a yaw as a unit quaternion; sometimes anything at all.
fn orientation() -> BoxedStrategy<[f64; 4]> {
    prop_oneof![
        6 => (-7.0..7.0f64).prop_map(|yaw: f64| {
            let (s, c) = (yaw / 2.0).sin_cos();
            [c, 0.0, 0.0, s]
        }),
        1 => Just([0.0; 4]),
        1 => Just([f64::MIN_POSITIVE / 4.0, 0.0, 0.0, 0.0]),
        2 => [coordinate(), coordinate(), coordinate(), coordinate()],
    ]
    .boxed()
}

fn pose() -> BoxedStrategy<Pose> {
    (
        edge_u64(),
        [coordinate(), coordinate(), coordinate()],
        orientation(),
    )
        .prop_map(|(seq, position_m, orientation)| Pose {
            header: Header {
                seq,
                stamp_ns: 0,
                ..Default::default()
            },
            position_m,
            orientation,
        })
        .boxed()
}

fn stamp() -> BoxedStrategy<Stamp> {
    prop_oneof![
        8 => (0i64..2_000_000_000).prop_map(Stamp::Ago),
        1 => (-5_000_000_000i64..0).prop_map(Stamp::Ago),
        1 => edge_u64().prop_map(Stamp::At),
    ]
    .boxed()
}

fn episode_event() -> BoxedStrategy<EpisodeEvent> {
    let kind = prop_oneof![
        3 => Just(EpisodeEventKind::Started),
        1 => Just(EpisodeEventKind::Ended),
        1 => Just(EpisodeEventKind::Discarded),
        1 => Just(EpisodeEventKind::InterventionStarted),
        1 => Just(EpisodeEventKind::InterventionEnded),
        1 => Just(EpisodeEventKind::Saved),
    ];
    let episode_kind = prop_oneof![Just(EpisodeKind::Demonstration), Just(EpisodeKind::Rollout)];
    (edge_u64(), kind, episode_kind)
        .prop_map(|(episode_id, kind, episode_kind)| EpisodeEvent {
            episode_id,
            kind,
            episode_kind,
            ..EpisodeEvent::default()
        })
        .boxed()
}

fn input() -> BoxedStrategy<Input> {
    prop_oneof![
        4 => episode_event().prop_map(Input::Episode),
        24 => prop::collection::vec((stamp(), pose()), 1..3).prop_map(Input::Poses),
        // Now and then a burst longer than the pilot keeps.
        1 => (stamp(), pose()).prop_map(|p| Input::Poses(vec![p; HISTORY + 5])),
        8 => pose().prop_map(Input::Target),
        8 => pose().prop_map(Input::Obstacle),
        24 => Just(Input::Tick),
    ]
    .boxed()
}

/// The clock before each input: mostly ahead by up to 50 ms, sometimes back, sometimes at an
/// end of its range.
fn clock(now: u64, step: i64, jump: Option<u64>) -> u64 {
    jump.unwrap_or_else(|| now.saturating_add_signed(step))
}

fn clock_step() -> impl Strategy<Value = (i64, Option<u64>)> {
    prop_oneof![
        8 => (0i64..50_000_000).prop_map(|s| (s, None)),
        2 => (-5_000_000_000i64..0).prop_map(|s| (s, None)),
        1 => edge_u64().prop_map(|t| (0, Some(t))),
    ]
}

fn config(supervise: bool, reaction_s: f64) -> Config {
    let params = Params {
        supervise,
        reaction_s,
        ..Params::default()
    };
    crate::params::config(&params).unwrap().0
}

/// Sane by the rules `pose` applies: what a working sim sends.
fn sane(pose: &Pose, stamp_ns: u64, now_ns: u64) -> bool {
    let finite = pose
        .position_m
        .iter()
        .chain(&pose.orientation)
        .all(|c| c.is_finite());
    let norm = pose.orientation.iter().map(|c| c * c).sum::<f64>().sqrt();
    finite
        && Vector3::from(pose.position_m).norm() <= MAX_POSITION_M
        && (norm - 1.0).abs() <= UNIT_TOLERANCE
        && stamp_ns <= now_ns.saturating_add(MAX_AHEAD_NS)
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config())]

    #[test]
    fn whatever_arrives_the_sticks_are_finite_and_quantised(
        start in edge_u64(),
        supervise in any::<bool>(),
        reaction_s in prop_oneof![Just(0.0), Just(0.25), Just(3599.0)],
        flying in prop_oneof![Just(None), Just(Some(EpisodeKind::Demonstration))],
        inputs in prop::collection::vec((input(), clock_step()), 0..40),
    ) {
        let config = config(supervise, reaction_s);
        let gain = config.style.gain;
        let mut human = ScriptedHuman::new(&config, flying).unwrap();
        let mut now = start;
        for (input, (step, jump)) in inputs {
            now = clock(now, step, jump);
            match input {
                Input::Episode(e) => human.episode(&e),
                Input::Poses(poses) => {
                    for (stamp, mut pose) in poses {
                        pose.header.stamp_ns = match stamp {
                            Stamp::Ago(ns) => now.saturating_add_signed(-ns),
                            Stamp::At(at) => at,
                        };
                        let (stamp_ns, expected) = (pose.header.stamp_ns, sane(&pose, pose.header.stamp_ns, now));
                        let accepted = human.pose(pose, now);
                        prop_assert_eq!(accepted.is_ok(), expected, "stamp {} now {}: {:?}", stamp_ns, now, accepted);
                    }
                    prop_assert!(human.seen.len() <= HISTORY);
                }
                Input::Target(t) => {
                    let expected = sane(&t, 0, now);
                    prop_assert_eq!(human.target(t).is_ok(), expected);
                }
                Input::Obstacle(o) => {
                    let finite = o.position_m.iter().all(|c| c.is_finite())
                        && Vector3::from(o.position_m).norm() <= MAX_POSITION_M;
                    prop_assert_eq!(human.obstacle(o).is_ok(), finite);
                }
                Input::Tick => {
                    let out = human.tick(now);
                    prop_assert_eq!(first_non_finite(&out), None, "{:?}", out);
                    prop_assert_eq!(out.axes.len(), 4);
                    prop_assert_eq!(out.axes[2], 0.0);
                    for a in &out.axes {
                        prop_assert!([-gain, 0.0, gain].contains(a), "{:?}", out.axes);
                    }
                    if out.deadman {
                        prop_assert!(out.axes.iter().all(|a| *a == 0.0), "deadman held while flying");
                    }
                }
            }
        }
    }
}

fn at(x: f64, stamp_ns: u64) -> Pose {
    Pose {
        header: Header {
            seq: 0,
            stamp_ns,
            ..Default::default()
        },
        position_m: [x, 0.0, 1.2],
        orientation: [1.0, 0.0, 0.0, 0.0],
    }
}

fn tag() -> Pose {
    // At x = 6 m, facing back along -x.
    Pose {
        position_m: [6.0, 0.0, 1.2],
        orientation: [0.0, 0.0, 0.0, 1.0],
        ..Pose::default()
    }
}

const S: u64 = 1_000_000_000;

/// A pose stamped at `u64::MAX` used to sit in the history unperceivable and hold up every pose
/// after it; now it is refused and the next pose is flown on.
#[test]
fn a_pose_from_the_far_future_is_refused_and_holds_nothing_up() {
    let mut human =
        ScriptedHuman::new(&config(true, 0.25), Some(EpisodeKind::Demonstration)).unwrap();
    human.target(tag()).unwrap();
    let now = 100 * S;
    assert!(matches!(
        human.pose(at(1.0, u64::MAX), now),
        Err(Absurd::Ahead { .. })
    ));
    human.pose(at(1.0, now), now).unwrap();
    assert_eq!(
        human.tick(now + S).axes[0],
        0.5,
        "flies forward on the pose after"
    );
}

/// Stamps going back (a restarted sim) start the history over instead of being perceived out
/// of order.
#[test]
fn stamps_going_back_start_the_history_over() {
    let mut human =
        ScriptedHuman::new(&config(true, 0.25), Some(EpisodeKind::Demonstration)).unwrap();
    for i in 0..10 {
        human.pose(at(1.0, 100 * S + i), 100 * S).unwrap();
    }
    human.pose(at(1.0, 5 * S), 100 * S).unwrap();
    assert_eq!(human.seen.len(), 1);
}

/// A million poses between two ticks: the pilot keeps a bounded history and still flies.
#[test]
fn a_million_poses_between_ticks_are_bounded() {
    let mut human =
        ScriptedHuman::new(&config(true, 0.25), Some(EpisodeKind::Demonstration)).unwrap();
    human.target(tag()).unwrap();
    for i in 0..1_000_000 {
        human.pose(at(1.0, S + i), 2 * S).unwrap();
    }
    assert!(human.seen.len() <= HISTORY);
    assert_eq!(human.tick(3 * S).axes[0], 0.5);
}
