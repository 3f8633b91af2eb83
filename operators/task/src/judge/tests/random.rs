//! The judge fed anything a peer could send, in any order: episode events for any id, states
//! and features with stamps at 0, `u64::MAX`, from the future and going backwards, areas that
//! are NaN, ±inf, huge, negative or subnormal, value vectors empty, short, mismatched with
//! their names or a million long; and a clock that stalls, jumps and runs backwards.

use proptest::prelude::*;

use super::*;

/// One thing that happens, before the clock is applied.
#[derive(Debug, Clone)]
enum Step {
    Time,
    State {
        episode: u64,
        collided: bool,
        stamp: Stamp,
    },
    Features {
        valid: bool,
        area: f32,
        shape: Shape,
        stamp: Stamp,
    },
    Episode {
        episode: u64,
        kind: EpisodeEventKind,
        outcome: TaskOutcome,
    },
}

/// A stamp relative to the receipt time.
#[derive(Debug, Clone, Copy)]
enum Stamp {
    Ago(u64),
    Ahead(u64),
    At(u64),
}

impl Stamp {
    fn at(self, received_ns: u64) -> u64 {
        match self {
            Stamp::Ago(dt) => received_ns.saturating_sub(dt),
            Stamp::Ahead(dt) => received_ns.saturating_add(dt),
            Stamp::At(t) => t,
        }
    }
}

/// Where the area sits among the values and names.
#[derive(Debug, Clone, Copy)]
enum Shape {
    /// 9 values, unnamed: the area is the 9th.
    Nine,
    /// Fewer than 9 values, unnamed: there is no area.
    Short(usize),
    /// Named `area` at this index, with this many values.
    Named { index: usize, values: usize },
    /// A million values, the area last and named.
    Million,
}

fn features(valid: bool, area: f32, shape: Shape, stamp_ns: u64) -> Features {
    let (values, names) = match shape {
        Shape::Nine => (9, None),
        Shape::Short(n) => (n, None),
        Shape::Named { index, values } => (values, Some(index)),
        Shape::Million => (1_000_000, Some(999_999)),
    };
    let mut v = vec![f32::NAN; values];
    let index = names.unwrap_or(8);
    if let Some(slot) = v.get_mut(index) {
        *slot = area;
    }
    let names = names.map_or_else(Vec::new, |index| {
        let mut names = vec![String::new(); index + 1];
        names[index] = "area".into();
        names
    });
    Features {
        header: Header {
            seq: 0,
            stamp_ns,
            ..Default::default()
        },
        values: v,
        names,
        valid,
        ..Features::default()
    }
}

// Plain numbers decoded into the steps (fast in debug builds, and shrinking towards 0 gives
// the dullest step: a tick of the clock, a stamp received at once, an area of 0).

fn decode_stamp(pick: u16, value: u64) -> Stamp {
    match pick % 100 {
        0..70 => Stamp::Ago(value % (2 * S)),
        70..80 => Stamp::Ahead(value % STAMP_SLACK_NS.saturating_add(2)),
        80..88 => Stamp::Ahead(STAMP_SLACK_NS.saturating_add(1 + value % S)),
        88..93 => Stamp::At(u64::MAX),
        93..96 => Stamp::At(0),
        _ => Stamp::At(value),
    }
}

fn decode_area(pick: u16, bits: u32) -> f32 {
    match pick % 100 {
        0..60 => f32::from(pick % 100) / 600.0, // 0 to ~0.1, around the 0.08 threshold
        60..65 => f32::NAN,
        65..68 => f32::INFINITY,
        68..71 => f32::NEG_INFINITY,
        71..74 => f32::MAX,
        74..77 => f32::from_bits(1 + bits % 0x007f_ffff), // subnormal
        77..80 => -0.0,
        80..83 => 1.0,
        83..86 => -0.25,
        86..89 => 1.5,
        _ => f32::from_bits(bits),
    }
}

fn decode_shape(pick: u16, value: u64) -> Shape {
    match pick % 1000 {
        0..800 => Shape::Nine,
        800..880 => Shape::Short((value % 9) as usize),
        880..999 => Shape::Named {
            index: (value % 12) as usize,
            values: ((value >> 8) % 12) as usize,
        },
        _ => Shape::Million,
    }
}

fn decode_step((kind, pick, a, b, bits): (u8, u16, u64, u64, u32)) -> Step {
    let episode = a % 4;
    match kind % 10 {
        0..2 => Step::Time,
        2..4 => Step::State {
            episode,
            collided: pick % 8 == 0,
            stamp: decode_stamp(pick / 8, b),
        },
        4..8 => Step::Features {
            valid: pick % 4 != 0,
            area: decode_area(pick / 4, bits),
            shape: decode_shape(pick / 3, a),
            stamp: decode_stamp(pick / 5, b),
        },
        _ => {
            let kinds = [
                EpisodeEventKind::Started,
                EpisodeEventKind::Started,
                EpisodeEventKind::Ended,
                EpisodeEventKind::Discarded,
                EpisodeEventKind::InterventionStarted,
                EpisodeEventKind::InterventionEnded,
                EpisodeEventKind::Saved,
            ];
            let outcomes = [
                TaskOutcome::Running,
                TaskOutcome::Success,
                TaskOutcome::Collision,
                TaskOutcome::Timeout,
                TaskOutcome::TargetLost,
                TaskOutcome::Aborted,
            ];
            Step::Episode {
                episode,
                kind: kinds[usize::from(pick) % kinds.len()],
                outcome: outcomes[(b % 6) as usize],
            }
        }
    }
}

/// How the receipt clock moves before a step: mostly forward, sometimes still, back, or set to
/// the ends of time.
fn decode_clock(pick: u16, value: u64, now: u64) -> u64 {
    match pick % 100 {
        0..80 => now.saturating_add(value % (S / 2)),
        80..88 => now,
        88..93 => now.saturating_sub(value % (5 * S)),
        93..96 => now.saturating_add(value % (60 * S)),
        96 => u64::MAX,
        97 => 0,
        _ => value,
    }
}

type Raw = ((u16, u64), (u8, u16, u64, u64, u32));

fn steps() -> impl Strategy<Value = Vec<Raw>> {
    prop::collection::vec(
        (
            (any::<u16>(), any::<u64>()),
            (
                any::<u8>(),
                any::<u16>(),
                any::<u64>(),
                any::<u64>(),
                any::<u32>(),
            ),
        ),
        1..200,
    )
}

/// What the judge must refuse, predicted independently of it.
fn absurd_stamp(stamp_ns: u64, received_ns: u64) -> bool {
    u128::from(stamp_ns) > u128::from(received_ns) + u128::from(STAMP_SLACK_NS)
}

fn absurd_area(f: &Features) -> bool {
    let index = f.names.iter().position(|n| n == "area").unwrap_or(8);
    f.valid
        && !f
            .values
            .get(index)
            .is_some_and(|a| a.is_finite() && *a >= 0.0 && *a <= 1.0)
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config())]

    /// Whatever arrives: no panic; exactly the absurd messages are refused, and a refusal
    /// changes nothing; each episode is judged at most once, only the one started last, with a
    /// finite, non-negative elapsed time; success only on an accepted area past the threshold.
    #[test]
    fn any_messages_in_any_order(start in any::<u64>(), raw in steps()) {
        let mut judge = Judge::new(rules());
        let (mut started, mut judged) = (None, Vec::<u64>::new());
        let mut now = start;
        for ((clock, dt), step) in raw {
            now = decode_clock(clock, dt, now);
            let before = judge.clone();
            let (verdict, refused) = match decode_step(step) {
                Step::Time => (judge.on_time(now), None),
                Step::State { episode, collided, stamp } => {
                    let s = state(episode, collided, stamp.at(now));
                    let expect = absurd_stamp(s.header.stamp_ns, now);
                    match judge.on_state(&s, now) {
                        Ok(v) => (v, Some((false, expect))),
                        Err(_) => (None, Some((true, expect))),
                    }
                }
                Step::Features { valid, area, shape, stamp } => {
                    let f = features(valid, area, shape, stamp.at(now));
                    let expect = absurd_stamp(f.header.stamp_ns, now) || absurd_area(&f);
                    let result = judge.on_features(&f, now);
                    if let Ok(Some(v)) = &result {
                        if v.outcome == TaskOutcome::Success {
                            let area = area_of(&f);
                            prop_assert!(area.is_ok_and(|a| a >= rules().success_area), "{:?}", area);
                        }
                    }
                    match result {
                        Ok(v) => (v, Some((false, expect))),
                        Err(_) => (None, Some((true, expect))),
                    }
                }
                Step::Episode { episode, kind, outcome } => {
                    let event = EpisodeEvent {
                        episode_id: episode,
                        kind,
                        outcome,
                        ..EpisodeEvent::default()
                    };
                    let verdict = judge.on_episode(&event, now);
                    if kind == EpisodeEventKind::Started {
                        if started != Some(episode) {
                            judged.retain(|&e| e != episode);
                        }
                        started = Some(episode);
                    }
                    (verdict, None)
                }
            };
            if let Some((was_refused, expected)) = refused {
                prop_assert_eq!(was_refused, expected, "refused or not, as predicted");
                if was_refused {
                    prop_assert_eq!(&judge, &before, "a refusal changes nothing");
                }
            }
            if let Some(v) = verdict {
                prop_assert_eq!(Some(v.id), started, "judged an episode that was not started last");
                prop_assert!(!judged.contains(&v.id), "episode {} judged twice", v.id);
                prop_assert!(v.elapsed_s.is_finite() && v.elapsed_s >= 0.0);
                prop_assert!(v.outcome != TaskOutcome::Running);
                judged.push(v.id);
            }
        }
    }
}
