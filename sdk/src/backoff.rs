//! Retrying a source that is not there yet or went away (an RTSP camera, a TCP autopilot):
//! waits that double from 0.25 s to 5 s, and one log line per change of state rather than
//! one per attempt. Network sources share it, so every operator reads its link the same way.

use std::time::Duration;

/// The first wait after a failure.
pub const BACKOFF_FIRST: Duration = Duration::from_millis(250);
/// The longest wait between attempts.
pub const BACKOFF_MAX: Duration = Duration::from_secs(5);

/// The state of a link being retried: whether it is down, why, and how long to wait next.
#[derive(Debug, Clone)]
pub struct Backoff {
    first: Duration,
    max: Duration,
    next: Duration,
    down: Option<String>,
}

/// What a failed attempt means for the caller.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failed {
    /// The reason differs from the last one logged (or the link was up): log this one.
    pub changed: bool,
    /// How long to wait before the next attempt.
    pub wait: Duration,
}

impl Default for Backoff {
    fn default() -> Self {
        Backoff::new(BACKOFF_FIRST, BACKOFF_MAX)
    }
}

impl Backoff {
    /// Waits from `first` (at least a millisecond), doubling up to `max` (a `max` below
    /// `first` is raised to it).
    pub fn new(first: Duration, max: Duration) -> Backoff {
        let first = first.max(Duration::from_millis(1));
        Backoff {
            first,
            max: max.max(first),
            next: first,
            down: None,
        }
    }

    /// An attempt failed for `reason`.
    pub fn failed(&mut self, reason: &str) -> Failed {
        let changed = self.down.as_deref() != Some(reason);
        if changed {
            self.down = Some(reason.to_owned());
        }
        let wait = self.next;
        self.next = (self.next.saturating_mul(2)).min(self.max);
        Failed { changed, wait }
    }

    /// A link that was up is lost for `reason` (the caller logs it): the next attempt comes
    /// at once, and its failure waits from the first wait.
    pub fn lost(&mut self, reason: &str) {
        self.down = Some(reason.to_owned());
        self.next = self.first;
    }

    /// The link is up. True when it was down (log that it is back); the waits start over.
    pub fn recovered(&mut self) -> bool {
        self.next = self.first;
        self.down.take().is_some()
    }

    /// Why the link is down, if it is.
    pub fn reason(&self) -> Option<&str> {
        self.down.as_deref()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waits_double_to_the_cap_and_start_over_once_back() {
        let mut backoff = Backoff::default();
        let waits: Vec<u64> = (0..7)
            .map(|_| backoff.failed("refused").wait.as_millis() as u64)
            .collect();
        assert_eq!(waits, [250, 500, 1000, 2000, 4000, 5000, 5000]);
        assert!(backoff.recovered());
        assert!(!backoff.recovered(), "back once, not twice");
        assert_eq!(backoff.failed("refused").wait, BACKOFF_FIRST);
    }

    #[test]
    fn one_line_per_change_of_reason() {
        let mut backoff = Backoff::default();
        let changed: Vec<bool> = ["refused", "refused", "timed out", "timed out", "refused"]
            .iter()
            .map(|reason| backoff.failed(reason).changed)
            .collect();
        assert_eq!(changed, [true, false, true, false, true]);
        assert_eq!(backoff.reason(), Some("refused"));
        backoff.recovered();
        assert!(
            backoff.failed("refused").changed,
            "down again after being up"
        );
    }
}
