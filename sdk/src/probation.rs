//! The first moments of a gap-free input's stream, held back until the routes have settled.
//!
//! Between Zenoh peers that have just met, the first few samples of a stream can take a route
//! that is about to close: a new publisher sends "blindly" to every fresh link (the router's
//! included) until each link's interest is finalized, the router forwards what it got, then the
//! blind route closes a moment before the direct one opens. [`super::settle`] closes that
//! window on the links of the subscribing session itself, but not the publisher's link to the
//! router: the recorder saw `t0/tick` as 21, 22, 23, 24 — then 28, 1.7 ms later, and every
//! seq from there on (a publisher started a few ms before the recorder subscribed, one start
//! in a hundred under load).
//!
//! An input that promises every message from its first one on (a recorder, a counting sink:
//! [`crate::Events::input_gapless`]) therefore holds its stream's first [`HOLD`] — from the
//! first arrival — and then [`trim`]s: whatever came before the last gap in that time came by
//! a route that closed, and is dropped. From the first message it delivers on, a gap is a real
//! loss. Other inputs deliver at once: a control loop must not wait 250 ms at start-up.

use std::time::{Duration, Instant};

use hitl_schemas::Header;

/// How long a gap-free input holds its stream's first messages. Routes settle within a few
/// round trips (the gap above closed after 1.7 ms); the margin is for a loaded machine. Only
/// the start of a stream waits this long.
pub const HOLD: Duration = Duration::from_millis(250);

/// What a gap-free input holds while its stream is young: each item with its header (`None`:
/// undecodable, kept for the loop to count).
#[derive(Debug)]
pub(crate) struct Held<T> {
    until: Option<Instant>,
    items: Vec<(Option<Header>, T)>,
}

impl<T> Default for Held<T> {
    fn default() -> Self {
        Held {
            until: None,
            items: Vec::new(),
        }
    }
}

/// What a hold released: the items to deliver, and how many it dropped as from before the
/// stream's last gap (repeats of a message already kept are dropped but not counted: they
/// lose nothing).
#[derive(Debug, PartialEq)]
pub(crate) struct Released<T> {
    pub items: Vec<T>,
    pub before_gap: usize,
}

impl<T> Held<T> {
    /// Holds `item`; the hold starts at the first one. Returns what it releases, trimmed, once
    /// the hold is over or `limit` items wait (a flood must not grow memory for 250 ms).
    pub(crate) fn hold(
        &mut self,
        header: Option<Header>,
        item: T,
        now: Instant,
        limit: usize,
    ) -> Option<Released<T>> {
        let until = *self.until.get_or_insert(now + HOLD);
        self.items.push((header, item));
        (now >= until || self.items.len() >= limit).then(|| self.release())
    }

    /// When the hold ends, once something arrived.
    pub(crate) fn until(&self) -> Option<Instant> {
        self.until
    }

    /// The held items without what came before the last gap, in arrival order.
    pub(crate) fn release(&mut self) -> Released<T> {
        let (items, before_gap) = trim(std::mem::take(&mut self.items));
        Released { items, before_gap }
    }
}

/// Drops every item before the last gap in seqs — a skip forward, or a seq that starts over
/// (below the run, or within it with another stamp: a restarted publisher) — and every repeat
/// of a message already kept (its seq and stamp again: the same message by a second route,
/// which loses nothing). Items without a header are kept where they are. Returns the items
/// and how many were dropped as from before the gap.
pub(crate) fn trim<T>(items: Vec<(Option<Header>, T)>) -> (Vec<T>, usize) {
    let mut start = 0;
    // The run kept so far: its first seq and the stamp of each seq from there, in order.
    let mut run: Option<(u64, Vec<u64>)> = None;
    let mut repeats = vec![false; items.len()];
    for (index, (header, _)) in items.iter().enumerate() {
        let Some(Header { seq, stamp_ns, .. }) = *header else {
            continue;
        };
        match &mut run {
            Some((first, stamps)) => {
                let offset = seq
                    .checked_sub(*first)
                    .and_then(|o| usize::try_from(o).ok());
                match offset {
                    Some(o) if o == stamps.len() => stamps.push(stamp_ns),
                    Some(o) if stamps.get(o) == Some(&stamp_ns) => repeats[index] = true,
                    _ => {
                        start = index;
                        run = Some((seq, vec![stamp_ns]));
                    }
                }
            }
            None => run = Some((seq, vec![stamp_ns])),
        }
    }
    let mut before_gap = 0;
    let kept = items
        .into_iter()
        .zip(repeats)
        .enumerate()
        .filter_map(|(index, ((header, item), repeat))| {
            let keep = header.is_none() || (index >= start && !repeat);
            if !keep && index < start && header.is_some() {
                before_gap += 1;
            }
            keep.then_some(item)
        })
        .collect();
    (kept, before_gap)
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// Each seq with a stamp of its own (a seq's every copy has the same stamp).
    fn header(seq: u64) -> Option<Header> {
        Some(Header {
            seq,
            stamp_ns: 1_000 + seq,
            ..Default::default()
        })
    }

    fn seqs(seqs: &[u64]) -> Vec<u64> {
        trim(seqs.iter().map(|&s| (header(s), s)).collect()).0
    }

    #[test]
    fn what_came_before_the_last_gap_is_dropped() {
        assert_eq!(seqs(&[21, 22, 23, 24, 28, 29]), vec![28, 29]);
        assert_eq!(seqs(&[1, 5, 6, 9, 10]), vec![9, 10]);
        assert_eq!(seqs(&[3, 4, 5]), vec![3, 4, 5]);
        assert_eq!(seqs(&[7, 0, 1]), vec![0, 1], "a restart starts over");
    }

    #[test]
    fn a_message_that_came_twice_is_kept_once() {
        // The router's copy of 0..=4, then the direct route from 3 on: nothing was lost.
        assert_eq!(
            seqs(&[0, 1, 2, 3, 4, 3, 4, 5, 6]),
            vec![0, 1, 2, 3, 4, 5, 6]
        );
        assert_eq!(seqs(&[0, 1, 0, 1, 2]), vec![0, 1, 2]);
        assert_eq!(
            seqs(&[4, 5, 3, 4]),
            vec![3, 4],
            "below the start is a restart"
        );
    }

    #[test]
    fn undecodable_items_stay_for_the_loop_to_count() {
        let (kept, before_gap) = trim(vec![(header(1), 'a'), (None, 'x'), (header(3), 'b')]);
        assert_eq!((kept, before_gap), (vec!['x', 'b'], 1));
    }

    #[test]
    fn the_hold_ends_after_its_time_or_at_the_limit() {
        let start = Instant::now();
        let mut held = Held::default();
        let released = |items, before_gap| Some(Released { items, before_gap });
        assert_eq!(held.hold(header(0), 0, start, 10), None);
        assert_eq!(held.until(), Some(start + HOLD));
        assert_eq!(held.hold(header(1), 1, start + HOLD / 2, 10), None);
        assert_eq!(
            held.hold(header(2), 2, start + HOLD, 10),
            released(vec![0, 1, 2], 0)
        );

        let mut held = Held::default();
        assert_eq!(held.hold(header(0), 0, start, 3), None);
        assert_eq!(held.hold(header(2), 2, start, 3), None);
        assert_eq!(held.hold(header(3), 3, start, 3), released(vec![2, 3], 1));
    }

    proptest! {
        /// Whatever arrived, what comes out is gap-free, made of what arrived, and as long as
        /// the stream's last run.
        #[test]
        fn the_longest_gap_free_tail_comes_out(items in prop::collection::vec(0u64..30, 0..60)) {
            let kept = seqs(&items);
            prop_assert!(items.is_empty() || !kept.is_empty());
            prop_assert!(kept.windows(2).all(|w| w[0].checked_add(1) == Some(w[1])));
            prop_assert!(kept.iter().all(|k| items.contains(k)));
            if let Some(last) = items.last() {
                prop_assert!(kept.contains(last), "{:?} left out the last item", kept);
            }
        }

        /// A stream that came partly twice (a second route's copy of a window of it) comes
        /// out whole, once.
        #[test]
        fn a_window_that_came_twice_loses_nothing(
            (len, from, to) in (1u64..40).prop_flat_map(|n| (Just(n), 0..n)).prop_flat_map(
                |(n, from)| (Just(n), Just(from), from..n)
            )
        ) {
            let mut items: Vec<u64> = (0..=to).collect();
            items.extend(from..len);
            prop_assert_eq!(seqs(&items), (0..len).collect::<Vec<_>>());
        }
    }
}
