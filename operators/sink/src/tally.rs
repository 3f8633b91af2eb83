//! The sink's accounting, pure: fed ticks in arrival order, it counts them and says where the
//! sequence broke. Counts and seqs come from peers, so any `u64` may arrive — `u64::MAX`, a
//! count going backwards — and nothing here may overflow: a tick after `u64::MAX` is a gap (no
//! successor exists), never a panic or a wrap to 0.

use std::fmt;

use hitl_schemas::Tick;

/// What the sink has seen so far.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Tally {
    pub received: u64,
    pub gaps: u64,
    /// Ticks whose payload does not start with their count (see the ticker).
    pub corrupt: u64,
    pub payload_bytes: u64,
    /// The previous tick's count and seq (`None` before the first).
    last: Option<(u64, u64)>,
}

/// Which number broke the sequence. `expected: None` means the previous one was `u64::MAX`,
/// which has no successor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gap {
    Count { expected: Option<u64>, got: u64 },
    Seq { expected: Option<u64>, got: u64 },
}

impl fmt::Display for Gap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (what, expected, got) = match *self {
            Gap::Count { expected, got } => ("count", expected, got),
            Gap::Seq { expected, got } => ("seq", expected, got),
        };
        match expected {
            Some(expected) => write!(f, "expected {what} {expected}, got {got}"),
            None => write!(f, "expected no {what} after {}, got {got}", u64::MAX),
        }
    }
}

impl Tally {
    /// Records `tick`; returns the discontinuity, if any. The first tick must have count 0
    /// (the ticker counts from 0) and may have any seq (the sink may join late on the seq).
    pub fn record(&mut self, tick: &Tick) -> Option<Gap> {
        self.received = self.received.saturating_add(1);
        let len = u64::try_from(tick.payload.len()).unwrap_or(u64::MAX);
        self.payload_bytes = self.payload_bytes.saturating_add(len);
        if tick
            .payload
            .get(..8)
            .is_some_and(|head| head != tick.count.to_le_bytes())
        {
            self.corrupt = self.corrupt.saturating_add(1);
        }
        let (count, seq) = (tick.count, tick.header.seq);
        let expected_count = match self.last {
            None => Some(0),
            Some((last, _)) => last.checked_add(1),
        };
        let expected_seq = self.last.map(|(_, last)| last.checked_add(1));
        let gap = if expected_count != Some(count) {
            Some(Gap::Count {
                expected: expected_count,
                got: count,
            })
        } else {
            expected_seq
                .filter(|expected| *expected != Some(seq))
                .map(|expected| Gap::Seq { expected, got: seq })
        };
        if gap.is_some() {
            self.gaps = self.gaps.saturating_add(1);
        }
        self.last = Some((count, seq));
        gap
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn tick(count: u64, seq: u64) -> Tick {
        Tick {
            header: hitl_schemas::Header {
                seq,
                stamp_ns: 1,
                ..Default::default()
            },
            count,
            payload: Default::default(),
        }
    }

    #[test]
    fn in_order_ticks_have_no_gaps_and_a_skip_is_one() {
        let mut tally = Tally::default();
        assert!(tally.record(&tick(0, 5)).is_none());
        assert!(tally.record(&tick(1, 6)).is_none());
        let gap = tally.record(&tick(3, 7)).unwrap();
        assert_eq!(gap.to_string(), "expected count 2, got 3");
        let gap = tally.record(&tick(4, 9)).unwrap();
        assert_eq!(gap.to_string(), "expected seq 8, got 9");
        assert_eq!(tally.gaps, 2);

        assert_eq!(tally.received, 4);
        assert_eq!(tally.corrupt, 0);
        let mut payload = 4u64.to_le_bytes().to_vec();
        payload.extend([0; 100]);
        tally.record(&Tick {
            payload: payload.into(),
            ..tick(5, 10)
        });
        assert_eq!(tally.corrupt, 1, "count 5 with a payload stamped 4");
    }

    #[test]
    fn nothing_follows_u64_max_and_nothing_overflows() {
        let mut tally = Tally::default();
        assert_eq!(
            tally.record(&tick(u64::MAX, u64::MAX)),
            Some(Gap::Count {
                expected: Some(0),
                got: u64::MAX
            })
        );
        let gap = tally.record(&tick(0, 0)).unwrap();
        assert_eq!(
            gap.to_string(),
            format!("expected no count after {}, got 0", u64::MAX)
        );
        // Back at 0: the count is in order again, the seq is not.
        let gap = tally.record(&tick(1, u64::MAX)).unwrap();
        assert_eq!(gap.to_string(), "expected seq 1, got 18446744073709551615");
        let gap = tally.record(&tick(2, 0)).unwrap();
        assert_eq!(
            gap.to_string(),
            format!("expected no seq after {}, got 0", u64::MAX)
        );
        assert_eq!((tally.received, tally.gaps), (4, 4));
    }

    #[test]
    fn counters_saturate() {
        let mut tally = Tally {
            received: u64::MAX,
            gaps: u64::MAX,
            corrupt: u64::MAX,
            payload_bytes: u64::MAX,
            last: None,
        };
        let mut payload = 9u64.to_le_bytes().to_vec();
        payload.push(0);
        tally.record(&Tick {
            payload: payload.into(),
            ..tick(7, 0)
        });
        assert_eq!(
            (
                tally.received,
                tally.gaps,
                tally.corrupt,
                tally.payload_bytes
            ),
            (u64::MAX, u64::MAX, u64::MAX, u64::MAX)
        );
    }

    /// Counts and seqs as a peer might send them: in order, repeated, skipping, going back,
    /// at and around `u64::MAX`.
    fn number() -> impl Strategy<Value = u64> {
        prop_oneof![
            4 => 0u64..8,
            1 => Just(u64::MAX),
            1 => (u64::MAX - 4)..=u64::MAX,
            1 => any::<u64>(),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(10_000))]

        /// Whatever arrives: no panic, every tick counted, and a tick is a gap exactly when its
        /// count (or, after the first, its seq) is not its predecessor's plus one.
        #[test]
        fn any_ticks_are_counted_and_every_break_is_a_gap(
            ticks in prop::collection::vec((any::<bool>(), number(), number(), 0usize..16), 0..64)
        ) {
            let mut tally = Tally::default();
            let mut last: Option<(u64, u64)> = None;
            let mut gaps = 0u64;
            for (follow, count, seq, len) in ticks.iter().copied() {
                // Half the ticks follow their predecessor (wrapping past u64::MAX to 0, which
                // must be a gap), so in-order runs are common.
                let (count, seq) = match last {
                    Some((c, s)) if follow => (c.wrapping_add(1), s.wrapping_add(1)),
                    None if follow => (0, seq),
                    _ => (count, seq),
                };
                let t = Tick {
                    payload: vec![0xA5; len].into(),
                    ..tick(count, seq)
                };
                let gap = tally.record(&t);
                let in_order = match last {
                    None => count == 0,
                    Some((c, s)) => {
                        c.checked_add(1) == Some(count) && s.checked_add(1) == Some(seq)
                    }
                };
                prop_assert_eq!(gap.is_none(), in_order, "{:?} after {:?}: {:?}", (count, seq), last, gap);
                gaps += u64::from(gap.is_some());
                last = Some((count, seq));
            }
            prop_assert_eq!(tally.received, ticks.len() as u64);
            prop_assert_eq!(tally.gaps, gaps);
            prop_assert!(tally.corrupt <= tally.received);
        }
    }
}
