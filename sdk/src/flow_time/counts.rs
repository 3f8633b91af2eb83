//! Message counts per data key: sent (as deliveries: one message times the inputs that receive
//! it) and received. The barrier compares their sums: equal means nothing is on the way.

use std::{
    collections::{BTreeMap, HashMap},
    sync::atomic::{AtomicU64, Ordering},
};

/// What this process's outputs sent, per key.
pub(crate) struct SentCounts {
    by_key: HashMap<String, (u64, AtomicU64)>,
}

impl SentCounts {
    pub(crate) fn new(fanout: &BTreeMap<String, u32>) -> SentCounts {
        SentCounts {
            by_key: fanout
                .iter()
                .map(|(key, n)| (key.clone(), (u64::from(*n), AtomicU64::new(0))))
                .collect(),
        }
    }

    /// One message goes out on `key`: as many deliveries as the flow has inputs on it. Counted
    /// before it is put, so a receipt never precedes its send in the sums.
    pub(crate) fn sending(&self, key: &str) {
        if let Some((fanout, count)) = self.by_key.get(key) {
            count.fetch_add(*fanout, Ordering::AcqRel);
        }
    }

    pub(crate) fn snapshot(&self) -> BTreeMap<String, u64> {
        self.by_key
            .iter()
            .map(|(key, (_, count))| (key.clone(), count.load(Ordering::Acquire)))
            .filter(|(_, n)| *n > 0)
            .collect()
    }
}

/// Which key an input's arrival counts under: its own for an exact key, the sample's for a
/// wildcard (a recorder's `**`); only the flow's data keys count.
pub(crate) struct ReceiveCount {
    exact: Option<String>,
    wildcard: bool,
    known: std::sync::Arc<super::FlowTime>,
}

impl ReceiveCount {
    pub(crate) fn new(key: &str, flow: &std::sync::Arc<super::FlowTime>) -> ReceiveCount {
        let wildcard = key.contains('*');
        ReceiveCount {
            exact: (!wildcard && flow.wiring.fanout.contains_key(key)).then(|| key.to_owned()),
            wildcard,
            known: std::sync::Arc::clone(flow),
        }
    }

    /// The key a sample that arrived on `sample_key` counts under, if any.
    pub(crate) fn key<'a>(&'a self, sample_key: &'a str) -> Option<&'a str> {
        if self.wildcard {
            self.known
                .wiring
                .fanout
                .contains_key(sample_key)
                .then_some(sample_key)
        } else {
            self.exact.as_deref()
        }
    }
}
