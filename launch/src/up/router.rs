use zenoh::{Session, Wait};

use hitl_sdk::zenoh_config;

use crate::host::port_is_free;

/// Opens the discovery router on `127.0.0.1:port`. `Ok(None)` when the port is taken — another
/// `hitl-flow up` on this machine hosts it already, and this flow's operators join that one.
pub fn host_router(port: u16) -> Result<Option<Session>, zenoh::Error> {
    host_router_with(port, &zenoh_config::router(port))
}

/// [`host_router`] with a configuration of the caller's (one that also listens on, or connects
/// to, other machines' endpoints); it must listen on `127.0.0.1:port`.
pub fn host_router_with(
    port: u16,
    config: &serde_json::Value,
) -> Result<Option<Session>, zenoh::Error> {
    if !port_is_free(port) {
        return Ok(None);
    }
    let config = zenoh_config::to_config(config)?;
    Ok(Some(zenoh::open(config).wait()?))
}
