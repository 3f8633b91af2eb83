//! What can go wrong starting the view; a client that misbehaves is dropped, not an error.

use std::net::SocketAddr;

#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    #[error("--throttle {given}: {reason} (expected OPERATOR/OUTPUT=HZ, e.g. sim/image=5)")]
    Throttle { given: String, reason: &'static str },
    #[error("cannot listen on {addr}: {source} (another view running? choose another --listen)")]
    Listen {
        addr: SocketAddr,
        source: std::io::Error,
    },
    #[error("cannot subscribe to the outputs of flow '{flow}': {reason}")]
    Subscribe { flow: String, reason: String },
    #[error("cannot start the view's {what}: {source}")]
    Start {
        what: &'static str,
        source: std::io::Error,
    },
}
