use tracing_subscriber::EnvFilter;

/// Logs to stderr, one line per event, for the launcher to prefix with the operator's name.
/// `RUST_LOG` overrides the default (`info`, Zenoh's own chatter at `warn`). Calling it twice is
/// harmless.
///
/// Zenoh's shared-memory watchdog logs "timer overrun" at error level whenever its thread is
/// scheduled late, which on a busy 2-core machine (camera, detector and policy all running) is
/// every few seconds; Zenoh documents it as safe to ignore, so the default filter drops it.
pub fn init_logging() {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| {
        EnvFilter::new(
            "info,zenoh=warn,zenoh_transport=warn,zenoh_shm::watchdog::periodic_task=off",
        )
    });
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .try_init();
}
