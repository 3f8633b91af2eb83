//! Per-output sequence accounting, pure: fed each message's `header.seq` in arrival order, it
//! counts the messages that never arrived. Seqs come from peers, so any `u64` may arrive and
//! nothing here may overflow.

use serde::{Deserialize, Serialize};

/// What one output's seqs said so far.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Seqs {
    /// Messages that arrived.
    pub received: u64,
    /// Messages missing between ones that arrived (a seq skipped ahead).
    pub lost: u64,
    /// Times the seq went back or repeated: the producer restarted (its seq starts at 0 again).
    pub restarts: u64,
    /// The first seq seen: messages before it were sent before the recorder listened.
    pub first_seq: Option<u64>,
    /// The last seq seen.
    pub last_seq: Option<u64>,
}

impl Seqs {
    /// Counts one arrival; returns how many messages are missing just before it.
    pub fn observe(&mut self, seq: u64) -> u64 {
        self.received = self.received.saturating_add(1);
        let missing = match self.last_seq {
            None => {
                self.first_seq = Some(seq);
                0
            }
            Some(last) if seq > last => seq - last - 1,
            Some(_) => {
                self.restarts = self.restarts.saturating_add(1);
                0
            }
        };
        self.lost = self.lost.saturating_add(missing);
        self.last_seq = Some(seq);
        missing
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    #[test]
    fn skips_are_lost_and_a_seq_going_back_is_a_restart() {
        let mut seqs = Seqs::default();
        let missing: Vec<u64> = [5, 6, 9, 10, 0, 1, u64::MAX, 3]
            .into_iter()
            .map(|s| seqs.observe(s))
            .collect();
        assert_eq!(missing, [0, 0, 2, 0, 0, 0, u64::MAX - 2, 0]);
        assert_eq!((seqs.received, seqs.restarts), (8, 2));
        assert_eq!((seqs.first_seq, seqs.last_seq), (Some(5), Some(3)));
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(10_000))]

        /// Dropping any subset of an in-order run is counted exactly.
        #[test]
        fn every_dropped_message_is_counted(start in any::<u64>(), kept in prop::collection::vec(any::<bool>(), 1..300)) {
            let mut seqs = Seqs::default();
            let run: Vec<u64> = (0..kept.len() as u64).map(|i| start.wrapping_add(i)).collect();
            // A run that wraps past u64::MAX is a restart, not in-order: keep it in range.
            prop_assume!(run.windows(2).all(|w| w[1] > w[0]));
            let arrived: Vec<u64> = run.iter().zip(&kept).filter(|(_, k)| **k).map(|(s, _)| *s).collect();
            prop_assume!(!arrived.is_empty());
            let mut missing = 0;
            for seq in &arrived {
                missing += seqs.observe(*seq);
            }
            let first = arrived[0];
            let last = arrived[arrived.len() - 1];
            prop_assert_eq!(missing, seqs.lost);
            prop_assert_eq!(seqs.lost + seqs.received, last - first + 1);
            prop_assert_eq!(seqs.restarts, 0);
        }

        /// Any seqs at all: no panic, and the counts stay consistent.
        #[test]
        fn any_seqs_are_survived(all in prop::collection::vec(any::<u64>(), 0..200)) {
            let mut seqs = Seqs::default();
            for seq in &all {
                seqs.observe(*seq);
            }
            prop_assert_eq!(seqs.received, all.len() as u64);
            prop_assert!(seqs.restarts < all.len().max(1) as u64);
        }
    }
}
