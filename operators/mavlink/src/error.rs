//! What can stop the mavlink operator, as one type: each message is the one line its failure
//! logs (what was tried, what to do), returned through `NodeError::operator` (exit 1).

use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum MavlinkError {
    #[error(
        "no HEARTBEAT from a vehicle on {url} within {:.1} s: is the autopilot powered, \
         wired to this url and sending MAVLink 2? (docs/devices/mavlink.md)",
        timeout.as_secs_f64()
    )]
    NoHeartbeat { url: String, timeout: Duration },
    #[error("cannot open {url}: {source} (check the device or address; docs/devices/mavlink.md)")]
    Open { url: String, source: std::io::Error },
    #[error("cannot start the link thread: {0}")]
    Thread(#[source] std::io::Error),
}
