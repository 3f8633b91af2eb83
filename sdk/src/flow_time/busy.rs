//! Work an operator handed to a thread of its own: while it is under way the operator is not at
//! rest, so the flow's time waits for it.
//!
//! The barrier sees an operator's event loops and its sends. A thread of the operator's own that
//! does work whose result the loop then sends (the recorder's writer closing an episode's file,
//! after which the loop acknowledges it as saved) is invisible to it: the loops are idle, nothing
//! is on the way, so time moved on while the disk was busy and the acknowledgement landed in
//! whichever step the disk allowed — the next episode began at a time that depended on the
//! machine. A [`Busy`] held for the work closes that gap: hand it to the thread with the work and
//! let the thread drop it only once it has given the result to the loop (the arrival then keeps
//! the loop busy until it has handled it).

use std::sync::{atomic::Ordering, Arc};

use super::FlowTime;

/// While a `Busy` lives, this operator answers the barrier "busy" and the flow's time waits.
/// A no-op on the wall clock. Dropping it on any path (the work done, failed or abandoned) is
/// what lets time go on, so keep it inside what the thread owns for the work.
#[must_use = "the operator is busy only while the Busy lives"]
pub struct Busy {
    flow: Option<&'static Arc<FlowTime>>,
}

impl std::fmt::Debug for Busy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Busy")
            .field("flow_time", &self.flow.is_some())
            .finish()
    }
}

/// Marks this operator busy until the returned [`Busy`] is dropped (see the module's docs).
pub fn busy() -> Busy {
    Busy::on(super::get())
}

impl Busy {
    fn on(flow: Option<&'static Arc<FlowTime>>) -> Busy {
        if let Some(flow) = flow {
            flow.busy.fetch_add(1, Ordering::AcqRel);
        }
        Busy { flow }
    }
}

impl Drop for Busy {
    fn drop(&mut self) {
        if let Some(flow) = self.flow {
            if flow.busy.fetch_sub(1, Ordering::AcqRel) == 1 {
                // The loops may have gone idle meanwhile and pushed "busy": say it is over now
                // rather than let the master wait to ask.
                flow.went_idle();
            }
        }
    }
}

impl FlowTime {
    /// Whether work handed to the operator's own threads is under way.
    pub(crate) fn is_busy(&self) -> bool {
        self.busy.load(Ordering::Acquire) > 0
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::flow_time::{participant, ClockWiring};

    #[test]
    fn an_operator_is_not_idle_while_any_busy_lives() {
        let flow: &'static Arc<FlowTime> =
            Box::leak(Box::new(Arc::new(FlowTime::new(ClockWiring {
                master: "sim".into(),
                start_ns: 1_000,
                participants: vec!["sim".into(), "recorder".into()],
                fanout: BTreeMap::new(),
            }))));
        let idle = || participant::report(flow, "recorder", false).idle;
        assert!(idle(), "no loops, no work: idle");
        let closing = Busy::on(Some(flow));
        let second = Busy::on(Some(flow));
        assert!(!idle());
        drop(closing);
        assert!(!idle(), "one of two is still under way");
        drop(second);
        assert!(idle());
        // On the wall clock there is nothing to hold.
        drop(Busy::on(None));
        assert!(idle());
    }
}
