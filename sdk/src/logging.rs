use tracing_subscriber::EnvFilter;

/// Logs to stderr, one line per event, for the launcher to prefix with the operator's name.
/// `RUST_LOG` overrides the default (`info`, Zenoh's own chatter at `warn`). Calling it twice is
/// harmless.
///
/// Zenoh's shared-memory watchdog logs "timer overrun" at error level whenever its thread is
/// scheduled late, which on a busy 2-core machine (camera, detector and policy all running) is
/// every few seconds; Zenoh documents it as safe to ignore, so the default filter drops it.
/// On a secured flow Zenoh's QUIC link warns on every connection that it skips the server's
/// name check, which it does by design there (security/tls.rs), and access control warns that
/// a link has several network interfaces, which matters only to rules by interface (ours go
/// by certificate): both lines are dropped too.
pub fn init_logging() {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        EnvFilter::new(
            "info,zenoh=warn,zenoh_transport=warn,zenoh_shm::watchdog::periodic_task=off,\
             zenoh_link_commons::quic::utils=error,\
             zenoh::net::routing::interceptor::access_control=error",
        )
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .try_init();
}

/// Counts a repeated problem and says when to log it: the 1st, 2nd, 4th, 8th… time, so a peer
/// sending garbage at any rate cannot flood the log, while the count still says how bad it is.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Throttle {
    count: u64,
}

impl Throttle {
    /// Counts one more; `Some(count so far)` when this one should be logged.
    pub fn hit(&mut self) -> Option<u64> {
        self.count = self.count.saturating_add(1);
        self.count.is_power_of_two().then_some(self.count)
    }

    pub fn count(&self) -> u64 {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::Throttle;

    #[test]
    fn logs_at_powers_of_two() {
        let mut t = Throttle::default();
        let logged: Vec<u64> = (0..20).filter_map(|_| t.hit()).collect();
        assert_eq!(logged, vec![1, 2, 4, 8, 16]);
        assert_eq!(t.count(), 20);
    }
}
