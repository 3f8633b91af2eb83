use tracing_subscriber::EnvFilter;

/// Logs to stderr, one line per event, for the launcher to prefix with the operator's name.
/// `RUST_LOG` overrides the default (`info`, Zenoh's own chatter at `warn`). Calling it twice is
/// harmless.
pub fn init_logging() {
    let filter = EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| EnvFilter::new("info,zenoh=warn,zenoh_transport=warn"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(false)
        .without_time()
        .try_init();
}
