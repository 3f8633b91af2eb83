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

/// How long a gap-free input holds its stream's first messages. Routes settle within a few
/// round trips (the gap above closed after 1.7 ms); the margin is for a loaded machine. Only
/// the start of a stream waits this long.
pub const HOLD: Duration = Duration::from_millis(250);

/// What a gap-free input holds while its stream is young: each item with its seq (`None`:
/// undecodable, kept for the loop to count).
#[derive(Debug)]
pub(crate) struct Held<T> {
    until: Option<Instant>,
    items: Vec<(Option<u64>, T)>,
}

impl<T> Default for Held<T> {
    fn default() -> Self {
        Held {
            until: None,
            items: Vec::new(),
        }
    }
}

impl<T> Held<T> {
    /// Holds `item`; the hold starts at the first one. Returns the held items, trimmed (with
    /// the count trimmed away), once the hold is over or `limit` items wait (a flood must not grow memory for 250 ms).
    pub(crate) fn hold(
        &mut self,
        seq: Option<u64>,
        item: T,
        now: Instant,
        limit: usize,
    ) -> Option<(Vec<T>, usize)> {
        let until = *self.until.get_or_insert(now + HOLD);
        self.items.push((seq, item));
        (now >= until || self.items.len() >= limit).then(|| self.release())
    }

    /// When the hold ends, once something arrived.
    pub(crate) fn until(&self) -> Option<Instant> {
        self.until
    }

    /// The held items without what came before the last gap, in arrival order, and how many
    /// were dropped as from before it.
    pub(crate) fn release(&mut self) -> (Vec<T>, usize) {
        let held = self.items.len();
        let kept = trim(std::mem::take(&mut self.items));
        let dropped = held - kept.len();
        (kept, dropped)
    }
}

/// Drops every item before the last gap in seqs (a skip forward, or a restart below the
/// stream's start) and every repeat of a seq already kept — the same message by a second
/// route, which loses nothing. Items without a seq are kept where they are.
pub(crate) fn trim<T>(items: Vec<(Option<u64>, T)>) -> Vec<T> {
    let mut start = 0;
    // The seqs kept so far run first..=last without a hole.
    let mut run: Option<(u64, u64)> = None;
    let mut repeats = vec![false; items.len()];
    for (index, (seq, _)) in items.iter().enumerate() {
        let Some(seq) = *seq else { continue };
        run = match run {
            Some((first, last)) if last.checked_add(1) == Some(seq) => Some((first, seq)),
            Some((first, last)) if (first..=last).contains(&seq) => {
                repeats[index] = true;
                Some((first, last))
            }
            Some(_) => {
                start = index;
                Some((seq, seq))
            }
            None => Some((seq, seq)),
        };
    }
    items
        .into_iter()
        .zip(repeats)
        .enumerate()
        .filter(|(index, ((seq, _), repeat))| (*index >= start && !repeat) || seq.is_none())
        .map(|(_, ((_, item), _))| item)
        .collect()
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn seqs(seqs: &[u64]) -> Vec<u64> {
        trim(seqs.iter().map(|&s| (Some(s), s)).collect())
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
        let kept = trim(vec![(Some(1), 'a'), (None, 'x'), (Some(3), 'b')]);
        assert_eq!(kept, vec!['x', 'b']);
    }

    #[test]
    fn the_hold_ends_after_its_time_or_at_the_limit() {
        let start = Instant::now();
        let mut held = Held::default();
        assert_eq!(held.hold(Some(0), 0, start, 10), None);
        assert_eq!(held.until(), Some(start + HOLD));
        assert_eq!(held.hold(Some(1), 1, start + HOLD / 2, 10), None);
        assert_eq!(
            held.hold(Some(2), 2, start + HOLD, 10),
            Some((vec![0, 1, 2], 0))
        );

        let mut held = Held::default();
        assert_eq!(held.hold(Some(0), 0, start, 3), None);
        assert_eq!(held.hold(Some(2), 2, start, 3), None);
        assert_eq!(held.hold(Some(3), 3, start, 3), Some((vec![2, 3], 1)));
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
