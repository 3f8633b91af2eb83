//! Zenoh configurations: the launcher's discovery router and each operator's peer session
//! (DESIGN §3): peer mode, multicast scouting off, explicit endpoints, gossip on. A flow on one
//! machine needs no configuration; a `zenoh:` section or `--zenoh-config` is merged on top.

use serde_json::{json, Value};

/// Default TCP port of the launcher's discovery router on loopback.
pub const DEFAULT_ROUTER_PORT: u16 = 7450;

/// Zenoh's transport limits for every session of a flow (docs/security.md, "Transport limits"
/// says why each value):
/// - `accept_pending` 512 (Zenoh: 100): links still in their handshake. A link that connects
///   and says nothing holds a place until `accept_timeout`; with 100 places, 100 silent TCP
///   connections kept every new session out of an agent's port. 512 stays well under the soft
///   limit of 1024 open files a service commonly gets, so the places run out before the
///   process's file descriptors do.
/// - `accept_timeout` 5 s (Zenoh: 10 s): how long such a link may hold its place. A real
///   handshake takes milliseconds; 5 s leaves it a margin of hundreds on a loaded 2-core
///   machine, where a session that misses it is only closed and tried again.
/// - `max_sessions` 256 (Zenoh: 1000): transports one session keeps; a flow's busiest session,
///   the router, has one per operator and tool — tens.
/// - `max_links` 1 (Zenoh's): one link per peer.
/// - `max_message_size` 264 MiB (Zenoh: 1 GiB): the largest message a receiver reassembles
///   per link. The largest a flow may legitimately send is an `Image` or a ticker's padded
///   `Tick` of 256 MiB (the sizes their params and decoders allow) with its other fields; a
///   start request with a shipped file is at most 86 MiB. Smaller would drop, unseen, messages
///   that every check accepted.
pub fn limits() -> Value {
    json!({
        "unicast": {
            "accept_pending": ACCEPT_PENDING,
            "accept_timeout": ACCEPT_TIMEOUT_MS,
            "max_sessions": 256,
            "max_links": 1,
        },
        "link": { "rx": { "max_message_size": MAX_MESSAGE_BYTES } },
    })
}

/// See [`limits`].
pub const ACCEPT_PENDING: u64 = 512;
/// See [`limits`].
pub const ACCEPT_TIMEOUT_MS: u64 = 5000;
/// See [`limits`].
pub const MAX_MESSAGE_BYTES: u64 = 264 << 20;

/// `config` with [`limits`] under its `transport`.
fn limited(mut config: Value) -> Value {
    merge(&mut config, &json!({ "transport": limits() }));
    config
}

/// The launcher's router: listens on `127.0.0.1:port` for discovery only.
pub fn router(port: u16) -> Value {
    limited(json!({
        "mode": "router",
        "listen": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": true } },
        "timestamping": { "enabled": { "router": false } },
        "transport": { "link": { "tx": { "lease": 2000 } } },
    }))
}

/// An operator's (or a CLI tool's) peer session: connects to the router, listens on an ephemeral
/// loopback port so other peers it learns of by gossip connect to it directly.
pub fn peer(router_port: u16) -> Value {
    limited(json!({
        "mode": "peer",
        "connect": { "endpoints": [format!("tcp/127.0.0.1:{router_port}")] },
        "listen": { "endpoints": ["tcp/127.0.0.1:0"] },
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": true } },
        // A lost peer is noticed in 2 s instead of Zenoh's default 10 s (DESIGN §10).
        "transport": { "link": { "tx": { "lease": 2000 } } },
        // Read-only admin space (`@/<zid>/peer`): what an input queries, once per peer, before
        // it subscribes, so no peer is still sending it samples blindly (sdk/src/settle.rs).
        "adminspace": { "enabled": true, "permissions": { "read": true, "write": false } },
    }))
}

/// A client session for tools (`ps`, `topic`): joins through the router without listening.
pub fn tool(router_port: u16) -> Value {
    limited(json!({
        "mode": "client",
        "connect": { "endpoints": [format!("tcp/127.0.0.1:{router_port}")] },
        "scouting": { "multicast": { "enabled": false } },
    }))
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

    #[test]
    fn every_session_gets_the_transport_limits_and_keeps_its_lease() {
        for config in [router(7450), peer(7450), tool(7450)] {
            let zenoh = to_config(&config).unwrap();
            let get = |key: &str| zenoh.get_json(key).unwrap();
            assert_eq!(get("transport/unicast/accept_pending"), "512");
            assert_eq!(get("transport/unicast/accept_timeout"), "5000");
            assert_eq!(get("transport/link/rx/max_message_size"), "276824064");
        }
        assert_eq!(peer(7450)["transport"]["link"]["tx"]["lease"], 2000);
    }
}
