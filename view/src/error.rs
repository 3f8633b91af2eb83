//! What can go wrong starting the view; a client that misbehaves is dropped, not an error.
//! Each message says the cause itself (no `source` chain), so `{:#}` prints it once.

use std::net::SocketAddr;

#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// (`given` is not repeated in the message: clap's own names it.)
    #[error("{reason} (expected OPERATOR/OUTPUT=HZ, e.g. sim/image=5)")]
    Throttle { given: String, reason: &'static str },
    #[error(
        "cannot listen on {addr}: {error} (another view running there? choose another address)"
    )]
    Listen {
        addr: SocketAddr,
        error: std::io::Error,
    },
    #[error("cannot subscribe to the outputs of flow '{flow}': {reason}")]
    Subscribe { flow: String, reason: String },
    #[error("cannot start the view's {what}: {error}")]
    Start {
        what: &'static str,
        error: std::io::Error,
    },
}
