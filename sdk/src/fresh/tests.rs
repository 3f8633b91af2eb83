use std::collections::{BTreeMap, BTreeSet};

use proptest::prelude::*;

use super::*;

const MAX_AGE: Duration = Duration::from_millis(200);
const NOW: u64 = 1_765_000_000_000_000_000;

fn header(stream: u64, seq: u64, stamp_ns: u64) -> Header {
    Header {
        seq,
        stamp_ns,
        stream,
    }
}

fn in_sync() -> Option<ClockOffset> {
    Some(ClockOffset {
        offset_ns: 0,
        error_ns: 0,
    })
}

#[test]
fn a_stream_in_order_is_acted_on_and_the_same_message_again_is_not() {
    let mut fresh = Freshness::new(MAX_AGE);
    for seq in 0..5 {
        let stamp = NOW + seq * 20_000_000;
        assert_eq!(
            fresh.check(&header(7, seq, stamp), stamp + 1_000, in_sync()),
            Ok(())
        );
    }
    let replayed = header(7, 4, NOW + 80_000_000);
    assert_eq!(
        fresh.check(&replayed, NOW + 80_000_000 + 1_000, in_sync()),
        Err(Stale::Repeated { seq: 4, last: 4 })
    );
}

#[test]
fn a_minute_old_command_is_too_old_even_from_a_stream_never_seen() {
    let mut fresh = Freshness::new(MAX_AGE);
    let minute = 60_000_000_000;
    assert_eq!(
        fresh.check(&header(9, 0, NOW), NOW + minute, in_sync()),
        Err(Stale::TooOld { age_ms: 60_000 })
    );
}

#[test]
fn the_offset_turns_the_senders_stamp_into_our_time() {
    let mut fresh = Freshness::new(MAX_AGE);
    // The sender's clock is 5 s ahead: its stamp NOW + 5 s is our NOW.
    let ahead = Some(ClockOffset {
        offset_ns: 5_000_000_000,
        error_ns: 100_000,
    });
    let stamp = NOW + 5_000_000_000;
    assert_eq!(
        fresh.check(&header(1, 0, stamp), NOW + 10_000_000, ahead),
        Ok(())
    );
    // Without the offset the same stamp is 5 s in the future.
    assert_eq!(
        Freshness::new(MAX_AGE).check(&header(1, 0, stamp), NOW + 10_000_000, in_sync()),
        Err(Stale::FromTheFuture { ahead_ms: 4_990 })
    );
}

#[test]
fn nothing_acts_before_the_senders_clock_answered_or_without_a_stream() {
    let mut fresh = Freshness::new(MAX_AGE);
    assert_eq!(
        fresh.check(&header(1, 0, NOW), NOW, None),
        Err(Stale::ClockUnknown)
    );
    assert_eq!(
        fresh.check(&header(0, 0, NOW), NOW, in_sync()),
        Err(Stale::NoStream)
    );
}

#[test]
fn a_new_stream_retires_the_old_one_for_good() {
    let mut fresh = Freshness::new(MAX_AGE);
    assert_eq!(fresh.check(&header(1, 10, NOW), NOW, in_sync()), Ok(()));
    assert_eq!(fresh.check(&header(2, 0, NOW), NOW, in_sync()), Ok(()));
    assert_eq!(
        fresh.check(&header(1, 11, NOW), NOW, in_sync()),
        Err(Stale::Retired { stream: 1 })
    );
    assert_eq!(fresh.current_stream(), Some(2));
}

/// One message offered: which of three streams, its seq, how old its stamp is and the clock's
/// error when it arrives.
#[derive(Debug, Clone)]
struct Offer {
    stream: u64,
    seq: u64,
    age_ms: i64,
    error_us: u64,
    later_ms: u64,
}

fn offers() -> impl Strategy<Value = Vec<Offer>> {
    prop::collection::vec(
        (1u64..4, 0u64..12, -400i64..400, 0u64..5_000, 0u64..50).prop_map(
            |(stream, seq, age_ms, error_us, later_ms)| Offer {
                stream,
                seq,
                age_ms,
                error_us,
                later_ms,
            },
        ),
        1..120,
    )
}

proptest! {
    /// Whatever arrives, in whatever order: no message (stream, seq) is acted on twice, each
    /// one acted on was within the bound, seqs acted on rise within a stream, and a stream
    /// left is never acted on again.
    #[test]
    fn no_message_acts_twice_or_stale_and_a_left_stream_stays_left(offers in offers()) {
        let mut fresh = Freshness::new(MAX_AGE);
        let mut acted: BTreeSet<(u64, u64)> = BTreeSet::new();
        let mut last_seq: BTreeMap<u64, u64> = BTreeMap::new();
        let mut left: BTreeSet<u64> = BTreeSet::new();
        let mut current: Option<u64> = None;
        let mut now = NOW;
        for offer in offers {
            now += offer.later_ms * 1_000_000;
            let stamp = (i128::from(now) - i128::from(offer.age_ms) * 1_000_000) as u64;
            let clock = Some(ClockOffset { offset_ns: 0, error_ns: offer.error_us * 1_000 });
            let verdict = fresh.check(&header(offer.stream, offer.seq, stamp), now, clock);
            if verdict.is_ok() {
                prop_assert!(acted.insert((offer.stream, offer.seq)), "acted twice: {offer:?}");
                let slack = MAX_AGE.as_nanos() as i128 + i128::from(offer.error_us) * 1_000;
                prop_assert!(i128::from(offer.age_ms).abs() * 1_000_000 <= slack, "stale: {offer:?}");
                if let Some(&last) = last_seq.get(&offer.stream) {
                    prop_assert!(offer.seq > last, "seq went back: {offer:?}");
                }
                prop_assert!(!left.contains(&offer.stream), "a left stream acted: {offer:?}");
                if let Some(previous) = current.filter(|&c| c != offer.stream) {
                    left.insert(previous);
                }
                current = Some(offer.stream);
                last_seq.insert(offer.stream, offer.seq);
            }
        }
    }

    /// The rule refuses nothing it should take: a fresh stream's rising seqs all act.
    #[test]
    fn a_fresh_stream_in_order_always_acts(gaps in prop::collection::vec(1u64..5, 1..60),
                                           age_ms in 0i64..200) {
        let mut fresh = Freshness::new(MAX_AGE);
        let mut seq = 0;
        for gap in gaps {
            seq += gap;
            let now = NOW + seq * 20_000_000;
            let stamp = now - age_ms as u64 * 1_000_000;
            prop_assert_eq!(fresh.check(&header(5, seq, stamp), now, in_sync()), Ok(()));
        }
    }
}
