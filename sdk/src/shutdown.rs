//! The operator's shutdown request: a flag that SIGINT, SIGTERM and [`Shutdown::trigger`] set,
//! and that wakes every waiting event loop at once — no waiter polls it on an interval.

use std::{
    sync::{
        atomic::{AtomicBool, Ordering},
        Arc, Condvar, Mutex, Weak,
    },
    time::{Duration, Instant},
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

    /// Sleeps for `duration` or until shutdown is requested, whichever comes first. True when
    /// the whole time passed and the operator is still running.
    pub(crate) fn sleep(&self, duration: Duration) -> bool {
        let sleeper = Arc::new(Sleeper::default());
        let weak: Weak<Sleeper> = Arc::downgrade(&sleeper);
        self.register(weak);
        // A duration too long to represent is no deadline: only the request ends it.
        let deadline = Instant::now().checked_add(duration);
        let mut woken = sleeper.woken.lock().unwrap_or_else(|e| e.into_inner());
        // Checked after registering, so a request between the two is not missed.
        while !*woken && !self.is_requested() {
            woken = match deadline {
                Some(deadline) => {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        break;
                    }
                    sleeper
                        .ready
                        .wait_timeout(woken, left)
                        .unwrap_or_else(|e| e.into_inner())
                        .0
                }
                None => sleeper.ready.wait(woken).unwrap_or_else(|e| e.into_inner()),
            };
        }
        !self.is_requested()
    }

    /// Registers a waiter to wake on [`Self::trigger`]; dropped waiters are forgotten.
    pub(crate) fn register(&self, waiter: Weak<dyn Wake>) {
        let mut waiters = self.waiters.lock().unwrap_or_else(|e| e.into_inner());
        waiters.retain(|w| w.strong_count() > 0);
        waiters.push(waiter);
    }
}

/// One [`Shutdown::sleep`]: woken by the request.
#[derive(Default)]
struct Sleeper {
    woken: Mutex<bool>,
    ready: Condvar,
}

impl Wake for Sleeper {
    fn wake(&self) {
        *self.woken.lock().unwrap_or_else(|e| e.into_inner()) = true;
        self.ready.notify_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sleep_ends_at_its_time_or_at_the_request() {
        let shutdown = Arc::new(Shutdown::default());
        assert!(shutdown.sleep(Duration::from_millis(1)), "still running");
        let trip = Arc::clone(&shutdown);
        let stopper = std::thread::Builder::new()
            .name("stopper".into())
            .spawn(move || trip.trigger())
            .unwrap();
        // A sleep without end ends when the request comes.
        assert!(!shutdown.sleep(Duration::MAX));
        stopper.join().unwrap();
        assert!(
            !shutdown.sleep(Duration::from_secs(3600)),
            "requested before"
        );
    }
}
