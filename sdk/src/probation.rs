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
    /// Holds `item`; the hold starts at the first one. Returns the held items, trimmed, once
    /// the hold is over or `limit` items wait (a flood must not grow memory for 250 ms).
    pub(crate) fn hold(
        &mut self,
        seq: Option<u64>,
        item: T,
        now: Instant,
        limit: usize,
    ) -> Option<Vec<T>> {
        let until = *self.until.get_or_insert(now + HOLD);
        self.items.push((seq, item));
        (now >= until || self.items.len() >= limit).then(|| self.release())
    }

    /// When the hold ends, once something arrived.
    pub(crate) fn until(&self) -> Option<Instant> {
        self.until
    }

    /// The held items without what came before the last gap, in arrival order.
    pub(crate) fn release(&mut self) -> Vec<T> {
        trim(std::mem::take(&mut self.items))
    }
}

/// Drops every item before the last gap in seqs (a seq that is not its predecessor's plus
/// one: a skip, a repeat or a restart). Items without a seq are kept where they are.
pub(crate) fn trim<T>(items: Vec<(Option<u64>, T)>) -> Vec<T> {
    let mut start = 0;
    let mut previous: Option<u64> = None;
    for (index, (seq, _)) in items.iter().enumerate() {
        if let Some(seq) = *seq {
            if previous.is_some_and(|p| p.checked_add(1) != Some(seq)) {
                start = index;
            }
            previous = Some(seq);
        }
    }
    items
        .into_iter()
        .enumerate()
        .filter(|(index, (seq, _))| *index >= start || seq.is_none())
        .map(|(_, (_, item))| item)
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
        assert_eq!(held.hold(Some(2), 2, start + HOLD, 10), Some(vec![0, 1, 2]));

        let mut held = Held::default();
        assert_eq!(held.hold(Some(0), 0, start, 2), None);
        assert_eq!(held.hold(Some(1), 1, start, 2), Some(vec![0, 1]));
    }

    proptest! {
        /// Whatever arrived, what comes out is gap-free, ends as the stream did, and is the
        /// longest such tail.
        #[test]
        fn the_longest_gap_free_tail_comes_out(items in prop::collection::vec(0u64..30, 0..60)) {
            let kept = seqs(&items);
            prop_assert!(items.ends_with(&kept));
            prop_assert!(items.is_empty() || !kept.is_empty());
            prop_assert!(kept.windows(2).all(|w| w[0].checked_add(1) == Some(w[1])));
            if let (Some(first), true) = (kept.first(), items.len() > kept.len()) {
                let before = items[items.len() - kept.len() - 1];
                prop_assert_ne!(before.checked_add(1), Some(*first));
            }
        }
    }
}
