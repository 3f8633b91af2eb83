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
    settings: Settings,
    velocity: Velocity,
    runs: Runs,
    last_ns: Option<u64>,
    /// Samples stamped earlier than `last_ns`, in order among themselves: a restart, if enough.
    earlier: Vec<Sample>,
    /// A sample stamped far after the stream's time, until the next says whether to believe it.
    ahead: Option<Sample>,
    timed: Vec<crate::velocity::Timed>,
}

/// Samples in a row stamped earlier than the stream's time, each after the one before, that
/// restart the stream's time.
pub const RESTART_AFTER: usize = 3;

/// A stamp this far after the one before is believed only if the next follows on from it.
pub const MAX_JUMP_NS: u64 = 5_000_000_000;

impl Ivt {
    pub fn new(settings: Settings) -> Self {
        Ivt {
            settings,
            velocity: Velocity::new(settings.window_ns / 2, settings.median),
            runs: Runs::new(Rules {
                threshold_deg_s: settings.threshold_deg_s,
                max_gap_ns: settings.max_gap_ns,
                min_fixation_ns: settings.min_fixation_ns,
            }),
            last_ns: None,
            earlier: Vec::new(),
            ahead: None,
            timed: Vec::new(),
        }
    }

    /// Takes one sample; gives every sample labelled since, in order. A position that is not
    /// finite is invalid. Stamps that cannot be believed never stop the filter for good:
    ///
    /// - one stamped more than [`MAX_JUMP_NS`] after the one before waits for the next: if that
    ///   one follows on from it, the time jumped (a tracker's clock was set); otherwise it was
    ///   absurd, and is invalid;
    /// - one stamped no later than the one before (a replay, a late sample) is invalid — unless
    ///   [`RESTART_AFTER`] in a row agree on the earlier time (a tracker restarted with a new
    ///   clock): then the filter labels what it holds, as if the stream had ended, and starts
    ///   over from them.
    pub fn push(&mut self, sample: Sample, done: &mut Vec<Labelled>) {
        let sample = Sample {
            at: sample.at.filter(|at| at.iter().all(|v| v.is_finite())),
            ..sample
        };
        if let Some(ahead) = self.ahead.take() {
            let follows = sample.t_ns > ahead.t_ns && sample.t_ns - ahead.t_ns <= MAX_JUMP_NS;
            if follows {
                self.place(ahead, done);
            } else {
                self.invalid_now(done);
            }
        }
        if self
            .last_ns
            .is_some_and(|last| sample.t_ns > last.saturating_add(MAX_JUMP_NS))
        {
            self.invalidate_earlier(done);
            self.ahead = Some(sample);
            return;
        }
        self.place(sample, done);
    }

    /// A sample whose stamp is believed: in time order, or one of a run of earlier ones.
    fn place(&mut self, sample: Sample, done: &mut Vec<Labelled>) {
        if self.last_ns.is_none_or(|last| sample.t_ns > last) {
            self.invalidate_earlier(done);
            self.take(sample, done);
            return;
        }
        let continues = self
            .earlier
            .last()
            .is_none_or(|before: &Sample| sample.t_ns > before.t_ns);
        if !continues {
            self.invalidate_earlier(done);
        }
        self.earlier.push(sample);
        if self.earlier.len() >= RESTART_AFTER {
            let restart = std::mem::take(&mut self.earlier);
            self.flush(done);
            // Everything is out: the speeds start afresh on the new time.
            self.velocity = Velocity::new(self.settings.window_ns / 2, self.settings.median);
            self.last_ns = None;
            for sample in restart {
                self.take(sample, done);
            }
        }
    }

    /// One invalid sample at the stream's time.
    fn invalid_now(&mut self, done: &mut Vec<Labelled>) {
        let t_ns = self.last_ns.unwrap_or(0);
        self.velocity
            .push(Sample { t_ns, at: None }, &mut self.timed);
        self.feed(done);
    }

    /// A sample in time order.
    fn take(&mut self, sample: Sample, done: &mut Vec<Labelled>) {
        self.last_ns = Some(sample.t_ns);
        self.velocity.push(sample, &mut self.timed);
        self.feed(done);
    }

    /// The samples stamped earlier than the stream's time that were not followed by enough to
    /// restart it: invalid, at the stream's time.
    fn invalidate_earlier(&mut self, done: &mut Vec<Labelled>) {
        let t_ns = self.last_ns.unwrap_or(0);
        for _ in std::mem::take(&mut self.earlier) {
            self.velocity
                .push(Sample { t_ns, at: None }, &mut self.timed);
            self.feed(done);
        }
    }

    /// Labels everything held, as if the stream ended here (the tracker went quiet).
    pub fn flush(&mut self, done: &mut Vec<Labelled>) {
        if self.ahead.take().is_some() {
            self.invalid_now(done);
        }
        self.invalidate_earlier(done);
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
