//! The second stage: slow samples in a row make a fixation once they last long enough. A run of
//! slow samples goes on across a short gap (a blink, a lost sample) when the eye is where it was
//! before the gap; a long gap, a fast sample or one whose speed is unknown ends it. A run that
//! ends too short is unclassified. Labels are final once given, so the stage holds a sample only
//! while its run is undecided: at most the minimum fixation plus the longest gap bridged.

use std::collections::VecDeque;

use hitl_schemas::GazeLabel;

use crate::velocity::Timed;

/// What the I-VT rule makes of a sample, with the thresholds that decide it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rules {
    pub threshold_deg_s: f64,
    pub max_gap_ns: u64,
    pub min_fixation_ns: u64,
}

/// A sample's label and fixation number (0 outside a fixation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Labelled {
    pub label: GazeLabel,
    pub fixation: u64,
    pub speed: Option<f64>,
}

/// At most this many samples wait for their run to be decided; past it the run is cut short
/// (only a peer whose stamps barely advance gets there).
const MAX_HELD: usize = 1 << 16;

struct Run {
    first_ns: u64,
    last_ns: u64,
    last_at: [f64; 2],
    /// The fixation's number once it lasted long enough.
    fixation: Option<u64>,
    /// Sequence numbers of its samples still unlabelled.
    waiting: Vec<u64>,
    /// An invalid sample came after its last slow one.
    in_gap: bool,
}

/// A sample not yet out: its label and fixation number once decided, and its speed.
type Held = (Option<(GazeLabel, u64)>, Option<f64>);

pub struct Runs {
    rules: Rules,
    /// Samples not yet out, the first one numbered `first_seq`.
    held: VecDeque<Held>,
    first_seq: u64,
    run: Option<Run>,
    fixations: u64,
}

impl Runs {
    pub fn new(rules: Rules) -> Self {
        Runs {
            rules,
            held: VecDeque::new(),
            first_seq: 0,
            run: None,
            fixations: 0,
        }
    }

    pub fn push(&mut self, timed: Timed, done: &mut Vec<Labelled>) {
        let seq = self.first_seq + self.held.len() as u64;
        let t = timed.sample.t_ns;
        let label = match (timed.sample.at, timed.speed) {
            (None, _) => {
                if self
                    .run
                    .as_ref()
                    .is_some_and(|run| t.saturating_sub(run.last_ns) > self.rules.max_gap_ns)
                {
                    self.close();
                }
                if let Some(run) = &mut self.run {
                    run.in_gap = true;
                }
                Some((GazeLabel::Invalid, 0))
            }
            (Some(at), Some(speed)) if speed <= self.rules.threshold_deg_s => {
                self.slow(seq, t, at);
                None
            }
            (Some(_), speed) => {
                self.close();
                Some(if speed.is_some() {
                    (GazeLabel::Saccade, 0)
                } else {
                    (GazeLabel::Unclassified, 0)
                })
            }
        };
        self.held.push_back((label, timed.speed));
        if let Some(run) = &self.run {
            if run.fixation.is_some() {
                self.label_waiting();
            }
        }
        if self.held.len() > MAX_HELD {
            self.close();
        }
        self.release(done);
    }

    /// The rest, as if the stream ended here.
    pub fn flush(&mut self, done: &mut Vec<Labelled>) {
        self.close();
        self.release(done);
    }

    /// A slow sample: it goes on the run, across a gap only where the eye stayed put.
    fn slow(&mut self, seq: u64, t: u64, at: [f64; 2]) {
        let goes_on = self.run.as_ref().is_some_and(|run| {
            !run.in_gap || {
                let gap_ns = t.saturating_sub(run.last_ns);
                let moved = (at[0] - run.last_at[0]).hypot(at[1] - run.last_at[1]);
                gap_ns <= self.rules.max_gap_ns
                    && moved <= self.rules.threshold_deg_s * gap_ns as f64 * 1e-9
            }
        });
        if !goes_on {
            self.close();
        }
        let run = self.run.get_or_insert(Run {
            first_ns: t,
            last_ns: t,
            last_at: at,
            fixation: None,
            waiting: Vec::new(),
            in_gap: false,
        });
        run.last_ns = t;
        run.last_at = at;
        run.in_gap = false;
        run.waiting.push(seq);
        if run.fixation.is_none() && t.saturating_sub(run.first_ns) >= self.rules.min_fixation_ns {
            self.fixations += 1;
            run.fixation = Some(self.fixations);
        }
    }

    /// Ends the run: its samples waiting are a fixation's, or unclassified if it was too short.
    fn close(&mut self) {
        self.label_waiting();
        self.run = None;
    }

    fn label_waiting(&mut self) {
        let Some(run) = &mut self.run else {
            return;
        };
        let (label, fixation) = match run.fixation {
            Some(n) => (GazeLabel::Fixation, n),
            None => (GazeLabel::Unclassified, 0),
        };
        for seq in run.waiting.drain(..) {
            let index = seq.saturating_sub(self.first_seq);
            if let Some(slot) = usize::try_from(index)
                .ok()
                .and_then(|i| self.held.get_mut(i))
            {
                slot.0 = Some((label, fixation));
            }
        }
    }

    fn release(&mut self, done: &mut Vec<Labelled>) {
        while let Some(&(Some((label, fixation)), speed)) = self.held.front() {
            self.held.pop_front();
            self.first_seq += 1;
            done.push(Labelled {
                label,
                fixation,
                speed,
            });
        }
    }
}
