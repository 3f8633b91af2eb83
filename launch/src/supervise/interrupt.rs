//! Ctrl-C and SIGTERM, listened for from a chosen moment on (`up` and the agent).
//!
//! `tokio::signal::ctrl_c()` installs its handler only when first polled, so a signal that
//! arrived between `up` announcing the flow (`flow_started`) and the first poll of its run loop
//! took the default action and killed `up` mid-flow, leaving its operators to the parent-death
//! signal instead of the ordered stop. [`Interrupts::listen`] installs both handlers at once.

use tokio::signal::unix::{signal, Signal, SignalKind};

/// Ctrl-C (SIGINT) and SIGTERM, caught from [`Interrupts::listen`] on.
#[derive(Debug)]
pub struct Interrupts {
    int: Option<Signal>,
    term: Option<Signal>,
}

impl Interrupts {
    /// Installs the handlers now. Must be called inside a Tokio runtime (`Runtime::enter`).
    /// A handler that cannot be installed leaves that signal's default action, as before.
    pub fn listen() -> Self {
        Self {
            int: signal(SignalKind::interrupt()).ok(),
            term: signal(SignalKind::terminate()).ok(),
        }
    }

    /// Resolves at the next SIGINT or SIGTERM.
    pub async fn recv(&mut self) {
        async fn next(signal: &mut Option<Signal>) {
            match signal {
                Some(signal) => {
                    signal.recv().await;
                }
                None => std::future::pending().await,
            }
        }
        tokio::select! {
            () = next(&mut self.int) => {}
            () = next(&mut self.term) => {}
        }
    }
}
