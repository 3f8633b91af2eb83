//! Zenoh configurations: the launcher's discovery router and each operator's peer session
//! (DESIGN §3): peer mode, multicast scouting off, explicit endpoints, gossip on. A flow on one
//! machine needs no configuration; a `zenoh:` section or `--zenoh-config` is merged on top.

use serde_json::{json, Value};

/// Default TCP port of the launcher's discovery router on loopback.
pub const DEFAULT_ROUTER_PORT: u16 = 7450;

/// The launcher's router: listens on `127.0.0.1:port` for discovery only.
pub fn router(port: u16) -> Value {
    json!({
        "mode": "router",
        "listen": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": true } },
        "timestamping": { "enabled": { "router": false } },
        "transport": { "link": { "tx": { "lease": 2000 } } },
    })
}

/// An operator's (or a CLI tool's) peer session: connects to the router, listens on an ephemeral
/// loopback port so other peers it learns of by gossip connect to it directly.
pub fn peer(router_port: u16) -> Value {
    json!({
        "mode": "peer",
        "connect": { "endpoints": [format!("tcp/127.0.0.1:{router_port}")] },
        "listen": { "endpoints": ["tcp/127.0.0.1:0"] },
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": true } },
        // A lost peer is noticed in 2 s instead of Zenoh's default 10 s (DESIGN §10).
        "transport": { "link": { "tx": { "lease": 2000 } } },
        // Read-only admin space (`@/<zid>/peer`): what an input queries, once per peer, before
        // it subscribes, so no peer is still sending it samples blindly (sdk/src/settle.rs).
        "adminspace": { "enabled": true, "permissions": { "read": true, "write": false } },
    })
}

/// A client session for tools (`ps`, `topic`): joins through the router without listening.
pub fn tool(router_port: u16) -> Value {
    json!({
        "mode": "client",
        "connect": { "endpoints": [format!("tcp/127.0.0.1:{router_port}")] },
        "scouting": { "multicast": { "enabled": false } },
    })
}

/// Deep-merges `overlay` into `base`: objects merge key by key, anything else replaces.
pub fn merge(base: &mut Value, overlay: &Value) {
    match (base, overlay) {
        (Value::Object(base), Value::Object(overlay)) => {
            for (key, value) in overlay {
                merge(base.entry(key.clone()).or_insert(Value::Null), value);
            }
        }
        (base, overlay) => *base = overlay.clone(),
    }
}

/// Turns a configuration into a Zenoh `Config`: a JSON object, or a string holding a whole
/// JSON5 configuration file (what `--zenoh-config FILE` passes through unchanged).
pub fn to_config(value: &Value) -> Result<zenoh::Config, zenoh::Error> {
    match value {
        Value::String(json5) => zenoh::Config::from_json5(json5),
        other => zenoh::Config::from_json5(&other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn merge_overrides_leaves_and_keeps_siblings() {
        let mut base = peer(7450);
        merge(
            &mut base,
            &json!({ "connect": { "endpoints": ["tcp/10.0.0.2:7447"] } }),
        );
        assert_eq!(base["connect"]["endpoints"][0], "tcp/10.0.0.2:7447");
        assert_eq!(base["mode"], "peer");
    }

    #[test]
    fn configs_are_valid_zenoh() {
        for config in [router(7450), peer(7450), tool(7450)] {
            to_config(&config).unwrap();
        }
    }
}
