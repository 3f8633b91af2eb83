//! When a frame goes out. OpenCV reads a file as fast as it can, so a file is paced by its own
//! timestamps (or `rate_hz`); a directory by `rate_hz`; a device or stream delivers at its own
//! rate, and `rate_hz` only thins what comes faster.

use std::time::{Duration, Instant};

use hitl_sdk::RunningFlag;

/// A file's timestamps that jump further than this are not waited for: pacing starts over
/// from that frame (a broken or concatenated file must not hang the camera).
const MAX_MEDIA_GAP: Duration = Duration::from_secs(10);
/// A file's frame step until two frames say otherwise.
const DEFAULT_STEP: Duration = Duration::from_nanos(1_000_000_000 / 30);

#[derive(Debug)]
pub(crate) enum Pace {
    /// A file, by its own timestamps: `anchor` is (when, media ms) of a frame the others are
    /// timed from; `last` the latest frame's; `step` the latest step between two frames.
    Media {
        anchor: Option<(Instant, f64)>,
        last: Option<(Instant, f64)>,
        step: Duration,
        /// When the first frame of the next pass is due (after a loop).
        resume: Option<Instant>,
    },
    /// A file or directory at a fixed rate.
    Fixed {
        next: Option<Instant>,
        period: Duration,
    },
    /// A device or stream, thinned to `rate_hz` on average: a schedule, not the time since the
    /// last frame, so jitter in the source does not lower the rate.
    AtMost {
        next: Option<Instant>,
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
                last: None,
                step: DEFAULT_STEP,
                resume: None,
            },
            (true, Some(period)) => Pace::Fixed { next: None, period },
            (false, Some(period)) => Pace::AtMost { next: None, period },
            (false, None) => Pace::Free,
        }
    }

    /// Waits for the frame's time; `media_ms` is a file's position at the frame. Counts in
    /// `late` the periods a fixed rate fell behind by.
    pub fn admit(&mut self, media_ms: Option<f64>, running: &RunningFlag, late: &mut u64) -> Admit {
        let now = Instant::now();
        let due = match self {
            Pace::Media {
                anchor,
                last,
                step,
                resume,
            } => media_due(anchor, last, step, resume, media_ms, now),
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
            Pace::AtMost { next, period } => {
                let due = next.unwrap_or(now);
                // A tenth of a period's slack for frames that come a little early.
                if now + *period / 10 < due {
                    return Admit::Drop;
                }
                // After a pause, at most one period of catching up.
                *next = Some((due + *period).max(now.checked_sub(*period).unwrap_or(now)));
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

    /// A looped file or directory starts over: its first frame comes one step after the last.
    pub fn restart(&mut self) {
        if let Pace::Media {
            anchor,
            last,
            step,
            resume,
        } = self
        {
            *resume = last.map(|(due, _)| due + *step);
            *anchor = None;
            *last = None;
        }
        // A fixed rate keeps its schedule across the loop; devices and streams never loop.
    }
}

/// When a file's frame at `media_ms` is due: its distance from the anchor frame in the file's
/// own time, started over where the timestamps go back or jump far ahead.
fn media_due(
    anchor: &mut Option<(Instant, f64)>,
    last: &mut Option<(Instant, f64)>,
    step: &mut Duration,
    resume: &mut Option<Instant>,
    media_ms: Option<f64>,
    now: Instant,
) -> Instant {
    let previous = *last;
    let ms = media_ms
        .filter(|ms| ms.is_finite())
        .or(previous.map(|(_, ms)| ms))
        .unwrap_or(0.0);
    let in_step = |from: f64| (0.0..=MAX_MEDIA_GAP.as_millis() as f64).contains(&(ms - from));
    let due = match (*anchor, previous) {
        (Some((when, from)), Some((_, last_ms))) if in_step(last_ms) => {
            when + Duration::from_micros(((ms - from) * 1000.0).max(0.0) as u64)
        }
        _ => {
            // The first frame, or timestamps that broke: one step after the last frame.
            let due = resume
                .take()
                .or(previous.map(|(due, _)| due + *step))
                .unwrap_or(now);
            *anchor = Some((due, ms));
            due
        }
    };
    if let Some((previous_due, _)) = previous {
        let gap = due.saturating_duration_since(previous_due);
        if !gap.is_zero() {
            *step = gap;
        }
    }
    *last = Some((due, ms));
    due
}
