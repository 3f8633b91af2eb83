//! The first stage of the filter: each sample's angular speed, from the valid samples around it
//! within half the velocity window (Tobii's I-VT "velocity calculator"). A sample leaves this
//! stage once no later sample can change its speed: once one half a window later has come.

use std::collections::VecDeque;

/// A gaze sample in angles: `at` is where the eye looks (degrees, horizontal and vertical, in one
/// linear frame), `None` for no usable sample. Stamps only increase (the filter sees to it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t_ns: u64,
    pub at: Option<[f64; 2]>,
}

/// A sample with its speed (degrees per second); `None` when it is invalid or stands alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timed {
    pub sample: Sample,
    pub speed: Option<f64>,
}

/// At most this many samples wait for their window to close: a tracker at 1200 Hz has 12 in a
/// 20 ms window; a peer stamping samples a nanosecond apart would otherwise fill memory.
const MAX_WINDOW: usize = 256;

pub struct Velocity {
    half_window_ns: u64,
    /// Positions through a moving median of three (Tobii's I-VT "noise reduction") before the
    /// speed is measured: it halves the noise's share of the speed and keeps a saccade's edge.
    median: bool,
    /// Samples still needed: those not yet out, and those out but still in the window of one
    /// that is not.
    window: VecDeque<Sample>,
    /// How many of `window`'s first samples are out already.
    out: usize,
}

impl Velocity {
    pub fn new(half_window_ns: u64, median: bool) -> Self {
        Velocity {
            half_window_ns,
            median,
            window: VecDeque::new(),
            out: 0,
        }
    }

    /// Takes one sample; gives the samples whose speed is now known, in order.
    pub fn push(&mut self, sample: Sample, done: &mut Vec<Timed>) {
        self.window.push_back(sample);
        while self.out < self.window.len() - 1
            && (self.settled(self.out) || self.window.len() - self.out > MAX_WINDOW)
        {
            done.push(self.timed(self.out));
            self.out += 1;
        }
        self.forget();
    }

    /// The rest, as if the stream ended here.
    pub fn flush(&mut self, done: &mut Vec<Timed>) {
        while self.out < self.window.len() {
            done.push(self.timed(self.out));
            self.out += 1;
        }
        self.forget();
    }

    /// Whether a later sample closes `i`'s window: one past its half window.
    fn settled(&self, i: usize) -> bool {
        let Some(sample) = self.window.get(i) else {
            return true;
        };
        self.window
            .back()
            .is_some_and(|newest| newest.t_ns.saturating_sub(sample.t_ns) > self.half_window_ns)
    }

    fn timed(&self, i: usize) -> Timed {
        let sample = self.window[i];
        let speed = sample.at.and_then(|_| {
            let first = self.reach(i, (0..i).rev());
            let last = self.reach(i, i + 1..self.window.len());
            let (a, b) = (self.window[first], self.window[last]);
            let (pa, pb) = (self.position(first)?, self.position(last)?);
            let dt_s = b.t_ns.checked_sub(a.t_ns).filter(|&dt| dt > 0)? as f64 * 1e-9;
            Some((pb[0] - pa[0]).hypot(pb[1] - pa[1]) / dt_s)
        });
        Timed { sample, speed }
    }

    /// Sample `j`'s position, through the median of it and its neighbours when all three are
    /// valid (the median per axis, so a moved trace moves its medians alike).
    fn position(&self, j: usize) -> Option<[f64; 2]> {
        let here = self.window.get(j)?.at?;
        if !self.median {
            return Some(here);
        }
        let around = j
            .checked_sub(1)
            .and_then(|before| self.window.get(before)?.at)
            .zip(self.window.get(j + 1).and_then(|after| after.at));
        Some(match around {
            Some((before, after)) => [
                median(before[0], here[0], after[0]),
                median(before[1], here[1], after[1]),
            ],
            None => here,
        })
    }

    /// The furthest valid sample from `i` along `towards` within half a window of `i`; `i`
    /// itself when there is none. An invalid sample in between is passed over: a lost sample
    /// within the window leaves the speed measurable, while a blink is longer than any window.
    fn reach(&self, i: usize, towards: impl Iterator<Item = usize>) -> usize {
        let t = self.window[i].t_ns;
        let mut furthest = i;
        for j in towards {
            let other = self.window[j];
            if other.t_ns.abs_diff(t) > self.half_window_ns {
                break;
            }
            if other.at.is_some() {
                furthest = j;
            }
        }
        furthest
    }

    /// Drops the samples out already that no sample still to come out can reach.
    fn forget(&mut self) {
        // Samples still to come are no earlier than the newest one.
        let horizon = self
            .window
            .get(self.out)
            .or(self.window.back())
            .map(|next| next.t_ns.saturating_sub(self.half_window_ns));
        // One sample before the horizon stays: the median of the first one reachable needs it.
        while self.out > 1 {
            let Some(second) = self.window.get(1) else {
                break;
            };
            if horizon.is_some_and(|h| second.t_ns >= h) && self.window.len() <= 2 * MAX_WINDOW {
                break;
            }
            self.window.pop_front();
            self.out -= 1;
        }
    }
}

fn median(a: f64, b: f64, c: f64) -> f64 {
    a.max(b).min(a.min(b).max(c))
}
