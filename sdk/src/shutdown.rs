//! The operator's shutdown request: a flag that SIGINT, SIGTERM and [`Shutdown::trigger`] set,
//! and that wakes every waiting event loop at once — no waiter polls it on an interval.

use std::sync::{
    atomic::{AtomicBool, Ordering},
    Arc, Mutex, Weak,
};

use crate::NodeError;

/// Something that sleeps until it is woken: an event loop's condition variable.
pub(crate) trait Wake: Send + Sync {
    fn wake(&self);
}

#[derive(Default)]
pub(crate) struct Shutdown {
    requested: AtomicBool,
    waiters: Mutex<Vec<Weak<dyn Wake>>>,
}

impl Shutdown {
    /// A shutdown flag that SIGINT and SIGTERM trip, from a named signal thread (a signal
    /// handler itself may not take the locks that waking a condition variable needs).
    pub(crate) fn on_signals() -> Result<Arc<Shutdown>, NodeError> {
        use signal_hook::{consts, iterator::Signals};
        let shutdown = Arc::new(Shutdown::default());
        let mut signals =
            Signals::new([consts::SIGINT, consts::SIGTERM]).map_err(NodeError::Signals)?;
        let handle = Arc::downgrade(&shutdown);
        std::thread::Builder::new()
            .name("hitl-signals".into())
            .spawn(move || {
                if signals.forever().next().is_some() {
                    if let Some(shutdown) = handle.upgrade() {
                        tracing::debug!("shutdown requested by signal");
                        shutdown.trigger();
                    }
                }
            })
            .map_err(|source| NodeError::Thread {
                what: "signal",
                source,
            })?;
        Ok(shutdown)
    }

    pub(crate) fn is_requested(&self) -> bool {
        self.requested.load(Ordering::Acquire)
    }

    /// Requests shutdown and wakes every registered waiter.
    pub(crate) fn trigger(&self) {
        self.requested.store(true, Ordering::Release);
        let waiters = self.waiters.lock().unwrap_or_else(|e| e.into_inner());
        for waiter in waiters.iter().filter_map(Weak::upgrade) {
            waiter.wake();
        }
    }

    /// Registers a waiter to wake on [`Self::trigger`]; dropped waiters are forgotten.
    pub(crate) fn register(&self, waiter: Weak<dyn Wake>) {
        let mut waiters = self.waiters.lock().unwrap_or_else(|e| e.into_inner());
        waiters.retain(|w| w.strong_count() > 0);
        waiters.push(waiter);
    }
}
