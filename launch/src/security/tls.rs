//! Mutual TLS on every link of a secured flow, carried by Zenoh's QUIC link (TLS 1.3 inside
//! QUIC). Every endpoint becomes `quic/` — the loopback ones too, since access control tells
//! machines apart by the certificate of each link, and a plain TCP link has none. Both ends
//! present a certificate of the lab CA; the server's name is not matched against its address
//! (machines are reached by IP and by addresses gossip hands out; the CA and access control by
//! common name do that job).
//!
//! Why QUIC and not Zenoh's `tls/` link: in Zenoh 1.10 that link reads and writes one rustls
//! session from two tasks at once (eclipse-zenoh/zenoh#2557, open), and a flow with traffic
//! both ways — the arbiter's commands and the vehicle's state — lost its link within seconds
//! ("handshake not complete", tried here). QUIC keeps a stream's sending and receiving apart.

use serde_json::{json, Value};

use super::{Identity, SecurityError};

/// Makes `config` (a session's JSON configuration) use `identity` on QUIC links only.
pub fn secure(config: &mut Value, identity: &Identity) -> Result<(), SecurityError> {
    let Some(object) = config.as_object_mut() else {
        return Err(SecurityError::WholeConfigFile);
    };
    for section in ["listen", "connect"] {
        if let Some(endpoints) = object
            .get_mut(section)
            .and_then(|s| s.get_mut("endpoints"))
            .and_then(Value::as_array_mut)
        {
            for endpoint in endpoints {
                *endpoint = json!(secure_endpoint(endpoint.as_str().unwrap_or_default())?);
            }
        }
    }
    let path = |p: &std::path::Path| json!(p.display().to_string());
    let tls = json!({
        "root_ca_certificate": path(&identity.ca),
        "listen_certificate": path(&identity.cert),
        "listen_private_key": path(&identity.key),
        "connect_certificate": path(&identity.cert),
        "connect_private_key": path(&identity.key),
        "enable_mtls": true,
        "verify_name_on_connect": false,
    });
    hitl_sdk::zenoh_config::merge(config, &json!({ "transport": { "link": { "tls": tls } } }));
    Ok(())
}

/// `tcp/host:port` → `quic/host:port` (UDP, same port); `quic/` stays; anything else
/// cannot carry a certificate here.
pub fn secure_endpoint(endpoint: &str) -> Result<String, SecurityError> {
    if endpoint.starts_with("quic/") {
        Ok(endpoint.to_owned())
    } else if let Some(address) = endpoint.strip_prefix("tcp/") {
        Ok(format!("quic/{address}"))
    } else {
        Err(SecurityError::NotSecurable(endpoint.to_owned()))
    }
}

/// Whether a session's configuration is a secured one (its links need certificates).
pub fn is_secured(config: &Value) -> bool {
    config
        .pointer("/transport/link/tls/enable_mtls")
        .and_then(Value::as_bool)
        .unwrap_or(false)
}
