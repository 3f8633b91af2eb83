//! When a frame goes out. OpenCV reads a file as fast as it can, so a file is paced by its own
//! timestamps (or `rate_hz`); a directory by `rate_hz`; a device or stream delivers at its own
//! rate, and `rate_hz` only drops what comes faster.

use std::time::{Duration, Instant};

use hitl_sdk::RunningFlag;

/// A file's timestamps that jump further than this are not waited for: pacing starts over
/// from that frame (a broken or concatenated file must not hang the camera).
const MAX_MEDIA_GAP: Duration = Duration::from_secs(10);

#[derive(Debug)]
pub(crate) enum Pace {
    /// A file, by its own timestamps: the anchor is (wall time, media time) of a frame.
    Media {
        anchor: Option<(Instant, f64)>,
        last_ms: f64,
    },
    /// A file or directory at a fixed rate.
    Fixed {
        next: Option<Instant>,
        period: Duration,
    },
    /// A device or stream, thinned to at most one frame per period.
    AtMost {
        last: Option<Instant>,
        period: Duration,
    },
    /// A device or stream, every frame.
    Free,
}

/// What to do with a frame.
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum Admit {
    Publish,
    /// Came faster than `rate_hz` (devices and streams).
    Drop,
    /// The operator was asked to stop while waiting.
    Stopped,
}

impl Pace {
    pub fn new(finite: bool, period: Option<Duration>) -> Pace {
        match (finite, period) {
            (true, None) => Pace::Media {
                anchor: None,
                last_ms: 0.0,
            },
            (true, Some(period)) => Pace::Fixed { next: None, period },
            (false, Some(period)) => Pace::AtMost { last: None, period },
            (false, None) => Pace::Free,
        }
    }

    /// Waits for the frame's time; `media_ms` is a file's position at the frame. Returns the
    /// number of frames the loop fell behind by in `late` (fixed rates only).
    pub fn admit(&mut self, media_ms: Option<f64>, running: &RunningFlag, late: &mut u64) -> Admit {
        let now = Instant::now();
        let due = match self {
            Pace::Media { anchor, last_ms } => {
                let ms = media_ms.filter(|ms| ms.is_finite()).unwrap_or(*last_ms);
                let jump = ms - *last_ms;
                *last_ms = ms;
                match anchor {
                    Some((wall, media0))
                        if (0.0..=MAX_MEDIA_GAP.as_millis() as f64).contains(&jump) =>
                    {
                        *wall + Duration::from_micros(((ms - *media0) * 1000.0).max(0.0) as u64)
                    }
                    _ => {
                        *anchor = Some((now, ms));
                        now
                    }
                }
            }
            Pace::Fixed { next, period } => {
                let due = next.unwrap_or(now);
                let mut following = due + *period;
                if following < now {
                    // Behind by more than a period: skip ahead instead of bursting.
                    *late += 1;
                    following = now + *period;
                }
                *next = Some(following);
                due
            }
            Pace::AtMost { last, period } => {
                // A tenth of a period's slack: a 30 fps device thinned to 15 keeps every second
                // frame even when its frames come a little early.
                if last.is_some_and(|l| now.duration_since(l) + *period / 10 < *period) {
                    return Admit::Drop;
                }
                *last = Some(now);
                now
            }
            Pace::Free => now,
        };
        let wait = due.saturating_duration_since(Instant::now());
        if !wait.is_zero() && !running.sleep(wait) {
            return Admit::Stopped;
        }
        if running.is_running() {
            Admit::Publish
        } else {
            Admit::Stopped
        }
    }

    /// A looped file or directory starts over: its first frame goes out at once.
    pub fn restart(&mut self) {
        match self {
            Pace::Media { anchor, .. } => *anchor = None,
            Pace::Fixed { next, .. } => *next = None,
            Pace::AtMost { .. } | Pace::Free => {}
        }
    }
}
