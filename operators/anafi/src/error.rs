//! What ends the anafi operator, each with what to do about it.

use std::{net::IpAddr, time::Duration};

use hitl_sdk::worker::WorkerError;

#[derive(Debug, thiserror::Error)]
pub enum AnafiError {
    #[error(
        "no Anafi connected at {ip} within {after:?} (Olympe's connect, stopped by \
         connect_timeout_s): is the drone on, and this machine on its Wi-Fi (192.168.42.x)? For \
         Parrot's Sphinx simulator set `ip: 10.202.0.1`"
    )]
    NoAnswer { ip: IpAddr, after: Duration },
    #[error(transparent)]
    Worker(#[from] WorkerError),
}
