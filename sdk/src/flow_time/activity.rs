//! What an event loop tells the barrier: whether it has handled everything it was given up to
//! flow time t, and what it received.

use std::collections::BTreeMap;

/// One event loop's state for the barrier, kept under the loop's lock.
#[derive(Debug, Default)]
pub(crate) struct Activity {
    /// Flow time of the loop's last look at its sources that found nothing to do (every timer
    /// due by then had fired, every arrival had been taken).
    checked_at_ns: u64,
    /// Something arrived since that look.
    dirty: bool,
    /// Messages received per data key, counted on arrival.
    received: BTreeMap<String, u64>,
}

impl Activity {
    /// The loop looked at flow time `now_ns` and found nothing to do. True when it was not
    /// idle at `now_ns` before: it just went idle.
    pub(crate) fn checked(&mut self, now_ns: u64) -> bool {
        let went_idle = !self.idle_at(now_ns);
        self.checked_at_ns = now_ns;
        self.dirty = false;
        went_idle
    }

    /// Something arrived for the loop (a message on `key` if it is a counted data key).
    pub(crate) fn arrived(&mut self, key: Option<&str>) {
        self.dirty = true;
        if let Some(key) = key {
            match self.received.get_mut(key) {
                Some(count) => *count += 1,
                None => {
                    self.received.insert(key.to_owned(), 1);
                }
            }
        }
    }

    /// Whether the loop has nothing left to do at flow time `t_ns`.
    pub(crate) fn idle_at(&self, t_ns: u64) -> bool {
        !self.dirty && self.checked_at_ns >= t_ns
    }

    pub(crate) fn received(&self) -> &BTreeMap<String, u64> {
        &self.received
    }
}

/// An event loop as the flow clock sees it.
pub(crate) trait LoopActivity: Send + Sync {
    /// Whether it is idle at `t_ns`, and what it received, read together under its lock.
    fn report(&self, t_ns: u64) -> (bool, BTreeMap<String, u64>);
    /// Wakes it: the clock moved and a timer may be due.
    fn wake(&self);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_arrival_keeps_a_loop_busy_until_its_next_empty_look() {
        let mut a = Activity::default();
        assert!(!a.idle_at(10), "never looked");
        assert!(a.checked(10), "went idle");
        assert!(!a.checked(10), "was idle already");
        assert!(a.idle_at(10));
        assert!(!a.idle_at(11), "has not looked at 11 yet");
        a.arrived(Some("k"));
        assert!(!a.idle_at(10));
        a.checked(10);
        assert!(a.idle_at(10));
        assert_eq!(a.received().get("k"), Some(&1));
    }
}
