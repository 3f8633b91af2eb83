//! When the flow is at rest at step t — every operator has handled everything stamped up to t
//! and nothing is on the way — decided from rounds ("waves") of reports, one per operator.
//!
//! One wave cannot tell: operators answer at different moments, so a message can be counted as
//! not yet sent by its sender and as received by another's answer to the same wave. Two waves
//! in a row with the same answers can (the four-counter method of distributed termination
//! detection): counts only grow, so an operator whose counts did not change between its two
//! answers did nothing in between, and every such interval contains the moment the second wave
//! began. At that moment every operator was idle and the sums were what the answers say; equal
//! sums then mean no message in flight.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};

/// One operator's answer to a wave.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepReport {
    pub operator: String,
    /// The flow time the operator has seen.
    pub t_ns: u64,
    /// Every loop has handled every arrival and every timer due by `t_ns`.
    pub idle: bool,
    /// Deliveries sent per data key (messages × receiving inputs).
    pub sent: BTreeMap<String, u64>,
    /// Messages received per data key.
    pub received: BTreeMap<String, u64>,
    /// At the start: wired inputs the operator has not subscribed to yet (what is sent before
    /// it does never reaches it). An operator with any is not idle then.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unsubscribed: Vec<String>,
}

/// What one wave says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// At rest: the next step may begin.
    Rest,
    /// These operators did not answer.
    Missing(Vec<String>),
    /// These operators have work left at t.
    Busy(Vec<String>),
    /// Every operator is idle, but the counts moved since the last wave: ask again.
    Changing,
    /// Idle and unchanged, but the sums differ per key (received − sent): a message on the way
    /// (negative), lost, or from outside the flow (positive). See [`Waves::absorb`].
    Unbalanced(BTreeMap<String, i64>),
}

/// The waves of one flow, step after step.
#[derive(Debug, Default)]
pub struct Waves {
    previous: Option<BTreeMap<String, StepReport>>,
    /// Deliveries that will never balance (lost, or sent from outside the flow), per key.
    offsets: BTreeMap<String, i64>,
}

impl Waves {
    /// A new step begins: earlier waves say nothing about it.
    pub fn begin(&mut self) {
        self.previous = None;
    }

    /// Judges one wave at step `t_ns`, from every operator in `expected`.
    pub fn observe(
        &mut self,
        t_ns: u64,
        expected: &BTreeSet<String>,
        wave: Vec<StepReport>,
    ) -> Verdict {
        let wave: BTreeMap<String, StepReport> =
            wave.into_iter().map(|r| (r.operator.clone(), r)).collect();
        let same = self.previous.as_ref() == Some(&wave);
        let missing: Vec<String> = expected
            .iter()
            .filter(|op| !wave.contains_key(*op))
            .cloned()
            .collect();
        let busy: Vec<String> = wave
            .values()
            .filter(|r| !(r.idle && r.t_ns >= t_ns))
            .map(|r| match r.unsubscribed.as_slice() {
                [] => r.operator.clone(),
                inputs => format!(
                    "{} (inputs not subscribed yet: {})",
                    r.operator,
                    inputs.join(", ")
                ),
            })
            .collect();
        let imbalance = self.imbalance(&wave);
        self.previous = Some(wave);
        if !missing.is_empty() {
            return Verdict::Missing(missing);
        }
        if !busy.is_empty() {
            return Verdict::Busy(busy);
        }
        if !same {
            return Verdict::Changing;
        }
        if imbalance.is_empty() {
            Verdict::Rest
        } else {
            Verdict::Unbalanced(imbalance)
        }
    }

    /// Received − sent − what was written off, per key where it is not zero.
    fn imbalance(&self, wave: &BTreeMap<String, StepReport>) -> BTreeMap<String, i64> {
        let mut sums: BTreeMap<String, i64> = BTreeMap::new();
        for report in wave.values() {
            for (key, n) in &report.received {
                *sums.entry(key.clone()).or_default() += to_i64(*n);
            }
            for (key, n) in &report.sent {
                *sums.entry(key.clone()).or_default() -= to_i64(*n);
            }
        }
        for (key, offset) in &self.offsets {
            *sums.entry(key.clone()).or_default() -= offset;
        }
        sums.retain(|_, n| *n != 0);
        sums
    }

    /// Whether the reports' sums agree on every key, what was written off aside: a cheap look
    /// before a wave is asked, not a verdict.
    pub(crate) fn balanced(&self, reports: &[StepReport]) -> bool {
        let wave: BTreeMap<String, StepReport> = reports
            .iter()
            .map(|r| (r.operator.clone(), r.clone()))
            .collect();
        self.imbalance(&wave).is_empty()
    }

    /// Writes `imbalance` off: deliveries that were lost (an operator that restarted, a
    /// subscriber that came late) or came from outside the flow will never balance, and the
    /// flow goes on without them.
    pub fn absorb(&mut self, imbalance: &BTreeMap<String, i64>) {
        for (key, n) in imbalance {
            *self.offsets.entry(key.clone()).or_default() += n;
        }
    }
}

fn to_i64(n: u64) -> i64 {
    i64::try_from(n).unwrap_or(i64::MAX)
}

#[cfg(test)]
mod tests;
