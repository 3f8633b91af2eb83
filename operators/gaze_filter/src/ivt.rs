//! The I-VT filter (velocity threshold identification, as in Salvucci & Goldberg 2000 and
//! Tobii's I-VT filter): speed, then runs. One label per sample, in order, each final once
//! given; a sample comes out at most half a velocity window + the minimum fixation + the
//! longest gap after it arrived, in stream time.

use crate::{
    runs::{Labelled, Rules, Runs},
    velocity::{Sample, Velocity},
};

/// The filter's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    pub threshold_deg_s: f64,
    pub window_ns: u64,
    pub max_gap_ns: u64,
    pub min_fixation_ns: u64,
    /// Positions through a moving median of three before the speed is measured.
    pub median: bool,
}

impl Settings {
    /// The longest a sample waits for its label, in stream time.
    pub fn delay_ns(&self) -> u64 {
        (self.window_ns / 2)
            .saturating_add(self.min_fixation_ns)
            .saturating_add(self.max_gap_ns)
    }
}

pub struct Ivt {
    velocity: Velocity,
    runs: Runs,
    last_ns: Option<u64>,
    timed: Vec<crate::velocity::Timed>,
}

impl Ivt {
    pub fn new(settings: Settings) -> Self {
        Ivt {
            velocity: Velocity::new(settings.window_ns / 2, settings.median),
            runs: Runs::new(Rules {
                threshold_deg_s: settings.threshold_deg_s,
                max_gap_ns: settings.max_gap_ns,
                min_fixation_ns: settings.min_fixation_ns,
            }),
            last_ns: None,
            timed: Vec::new(),
        }
    }

    /// Takes one sample; gives every sample labelled since, in order. A sample stamped no later
    /// than the one before it cannot be placed in time: it is invalid (and keeps the time order).
    /// A position that is not finite is invalid.
    pub fn push(&mut self, sample: Sample, done: &mut Vec<Labelled>) {
        let in_order = self.last_ns.is_none_or(|last| sample.t_ns > last);
        let t_ns = self
            .last_ns
            .map_or(sample.t_ns, |last| last.max(sample.t_ns));
        let at = sample
            .at
            .filter(|at| in_order && at.iter().all(|v| v.is_finite()));
        self.last_ns = Some(t_ns);
        self.velocity.push(Sample { t_ns, at }, &mut self.timed);
        self.feed(done);
    }

    /// Labels everything held, as if the stream ended here (the tracker went quiet).
    pub fn flush(&mut self, done: &mut Vec<Labelled>) {
        self.velocity.flush(&mut self.timed);
        self.feed(done);
        self.runs.flush(done);
    }

    fn feed(&mut self, done: &mut Vec<Labelled>) {
        for timed in self.timed.drain(..) {
            self.runs.push(timed, done);
        }
    }
}

/// A whole trace labelled at once: what the streaming filter gives for it, flushed at its end.
pub fn classify(settings: Settings, samples: &[Sample]) -> Vec<Labelled> {
    let mut ivt = Ivt::new(settings);
    let mut done = Vec::with_capacity(samples.len());
    for &sample in samples {
        ivt.push(sample, &mut done);
    }
    ivt.flush(&mut done);
    done
}
