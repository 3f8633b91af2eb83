//! The queue of an `every` input: every message in order, bounded, and for a gap-free input
//! the hold of its stream's first moments (see [`super::probation`]).

use std::{
    collections::VecDeque,
    sync::{
        atomic::{AtomicBool, Ordering},
        Arc,
    },
    time::Instant,
};

use hitl_schemas::Header;

use super::probation::{Held, Released};

#[derive(Debug)]
pub(crate) struct EveryQueue<T> {
    queue: VecDeque<T>,
    capacity: usize,
    /// Messages dropped because the operator was slower than the input: the oldest waiting, or
    /// for a gap-free input the one arriving (see [`Self::enqueue`]).
    overflowed: u64,
    /// A gap-free input (a recorder's): it promises every message from its first one on.
    gapless: bool,
    /// The input's name, for the line that says what the hold dropped.
    name: String,
    /// While a gap-free input's stream is young: what it holds back.
    held: Option<Held<T>>,
    /// Mirrors `held.is_some()` for Zenoh's callback, which decodes a header only while holding
    /// and looks before it takes the lock.
    holding: Arc<AtomicBool>,
}

impl<T> EveryQueue<T> {
    /// A queue of `capacity` (at least 1) for input `name`; `gapless` holds its stream's start.
    pub(crate) fn new(capacity: usize, gapless: bool, name: &str) -> Self {
        EveryQueue {
            queue: VecDeque::new(),
            capacity: capacity.max(1),
            overflowed: 0,
            gapless,
            name: name.into(),
            held: gapless.then(Held::default),
            holding: Arc::new(AtomicBool::new(gapless)),
        }
    }

    /// True while arrivals are held (so [`Self::push`] wants their headers); readable without
    /// the queue's lock. It turns false once, when the hold ends.
    pub(crate) fn holding(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.holding)
    }

    /// Queues an arrival (`header` matters only while holding); beyond the capacity the oldest
    /// one is dropped and counted, so a stalled operator cannot stall Zenoh's threads.
    pub(crate) fn push(&mut self, item: T, header: Option<Header>, now: Instant) {
        match &mut self.held {
            Some(held) => {
                if let Some(released) = held.hold(header, item, now, self.capacity) {
                    self.end_hold(released);
                }
            }
            None => self.enqueue(item),
        }
    }

    /// The oldest message with the overflow count so far; a hold that is over is released
    /// first (`now`), or at once (`None`: the loop drains what it was given before stopping).
    pub(crate) fn pop(&mut self, now: Option<Instant>) -> Option<(T, u64)> {
        let due = match (&self.held, now) {
            (Some(held), Some(now)) => held.until().is_some_and(|until| until <= now),
            (Some(_), None) => true,
            (None, _) => false,
        };
        if due {
            if let Some(released) = self.held.as_mut().map(Held::release) {
                self.end_hold(released);
            }
        }
        self.queue.pop_front().map(|item| (item, self.overflowed))
    }

    /// When a hold with something in it ends: the loop must look again then.
    pub(crate) fn deadline(&self) -> Option<Instant> {
        self.held.as_ref().and_then(Held::until)
    }

    fn end_hold(&mut self, Released { items, before_gap }: Released<T>) {
        self.held = None;
        self.holding.store(false, Ordering::Release);
        if before_gap > 0 {
            // Said once: these never reach the operator, so its own count starts after them.
            tracing::info!(
                "input '{}': the stream starts after a gap in its first {} ms; {trimmed} \
                 message(s) before it came by a route that closed and were dropped",
                self.name,
                super::probation::HOLD.as_millis(),
                trimmed = before_gap
            );
        }
        items.into_iter().for_each(|item| self.enqueue(item));
    }

    /// Queues `item`; when full, drops the oldest waiting message (a control loop wants the
    /// freshest) — or, for a gap-free input, `item` itself: dropping the oldest could drop the
    /// stream's first messages, which no seq gap would ever show (nothing before them was
    /// delivered), while dropping the arriving one leaves a gap after what was delivered, which
    /// the operator counts.
    fn enqueue(&mut self, item: T) {
        if self.queue.len() >= self.capacity {
            self.overflowed += 1;
            if self.gapless {
                return;
            }
            self.queue.pop_front();
        }
        self.queue.push_back(item);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::probation::HOLD;

    #[test]
    fn a_plain_queue_delivers_at_once_and_drops_the_oldest_when_full() {
        let now = Instant::now();
        let mut queue = EveryQueue::new(2, false, "in");
        for i in 0..3 {
            queue.push(i, None, now);
        }
        assert_eq!(queue.pop(Some(now)), Some((1, 1)));
        assert_eq!(queue.pop(Some(now)), Some((2, 1)));
        assert_eq!(queue.pop(Some(now)), None);
    }

    #[test]
    fn a_gapless_queue_holds_its_start_then_delivers_from_the_last_gap() {
        let start = Instant::now();
        let mut queue = EveryQueue::new(100, true, "in");
        let header = |seq| {
            Some(Header {
                seq,
                stamp_ns: seq,
                ..Default::default()
            })
        };
        for seq in [21, 22, 23, 24, 28, 29] {
            queue.push(seq, header(seq), start);
        }
        assert_eq!(queue.pop(Some(start)), None, "held");
        assert_eq!(queue.deadline(), Some(start + HOLD));
        assert_eq!(queue.pop(Some(start + HOLD)), Some((28, 0)));
        queue.push(30, header(30), start + HOLD);
        assert!(!queue.holding().load(Ordering::Acquire));
        assert_eq!(queue.pop(Some(start + HOLD)), Some((29, 0)));
        assert_eq!(queue.pop(Some(start + HOLD)), Some((30, 0)));
        assert_eq!(queue.deadline(), None);
    }

    #[test]
    fn a_full_gapless_queue_drops_the_arriving_message_so_the_loss_shows_as_a_gap() {
        let start = Instant::now();
        let mut queue = EveryQueue::new(3, true, "in");
        let header = |seq| {
            Some(Header {
                seq,
                stamp_ns: seq,
                ..Default::default()
            })
        };
        // The hold fills the queue at its limit; what comes next finds it full.
        for seq in 0..5 {
            queue.push(seq, header(seq), start);
        }
        let popped: Vec<(u64, u64)> = std::iter::from_fn(|| queue.pop(Some(start))).collect();
        assert_eq!(
            popped,
            vec![(0, 2), (1, 2), (2, 2)],
            "the head kept, 3 and 4 dropped"
        );
    }

    #[test]
    fn draining_releases_a_hold_at_once() {
        let start = Instant::now();
        let mut queue = EveryQueue::new(100, true, "in");
        queue.push(
            5,
            Some(Header {
                seq: 5,
                stamp_ns: 5,
                ..Default::default()
            }),
            start,
        );
        assert_eq!(queue.pop(None), Some((5, 0)));
    }
}
