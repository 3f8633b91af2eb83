//! Zenoh configurations of a flow that spans machines (DESIGN §10). On one machine operators
//! listen on loopback only; across machines every operator listens on all interfaces (an
//! ephemeral port) and gossip travels every hop, so each operator learns the others' addresses
//! through whichever link joins the two machines and connects to them directly: data goes
//! operator to operator, never through the agent or a router. Multicast stays off; one
//! `--connect` on either side joins the machines.

use serde_json::{json, Value};

use hitl_sdk::zenoh_config;

/// How quickly a lost link to another machine is tried again (Zenoh's default starts at 1 s
/// and backs off to 4 s; a returning radio link should be used at once).
fn fast_retry() -> Value {
    json!({ "period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2 })
}

/// Turns an operator's (or a router's) configuration into one that reaches other machines.
pub fn across_machines(config: &mut Value) {
    zenoh_config::merge(
        config,
        &json!({ "scouting": { "gossip": { "enabled": true, "multihop": true } } }),
    );
    if config.get("mode").and_then(Value::as_str) == Some("peer") {
        config["listen"] = json!({ "endpoints": ["tcp/0.0.0.0:0"] });
    }
}

/// The GCS's discovery router of a flow with remote machines: loopback for this machine's
/// operators and tools, plus `listen` (where agents may connect) and `connect` (agents or a
/// site router to reach).
pub fn router(port: u16, listen: &[String], connect: &[String]) -> Value {
    let mut config = zenoh_config::router(port);
    across_machines(&mut config);
    // Peers do not pass on what other peers declare: the router connects to every operator
    // it hears of, so this machine's tools (clients of the router) see the remote ones too.
    config["scouting"]["gossip"]["autoconnect"] = json!({ "router": ["router", "peer"] });
    add_endpoints(&mut config, listen, connect);
    config
}

/// The agent's own session: a peer on `127.0.0.1:port` (its operators and local tools connect
/// there), on `listen` (where a GCS connects) and connected to `connect`.
pub fn agent(port: u16, listen: &[String], connect: &[String]) -> Value {
    let mut config = json!({
        "mode": "peer",
        "listen": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": true, "multihop": true } },
        "transport": { "link": { "tx": { "lease": 2000 } } },
    });
    // What a GCS and every peer on its link reach: the limits matter here most.
    zenoh_config::merge(&mut config, &json!({ "transport": zenoh_config::limits() }));
    add_endpoints(&mut config, listen, connect);
    config
}

fn add_endpoints(config: &mut Value, listen: &[String], connect: &[String]) {
    if let Some(endpoints) = config["listen"]["endpoints"].as_array_mut() {
        endpoints.extend(listen.iter().map(|e| json!(e)));
    }
    if !connect.is_empty() {
        config["connect"] = json!({ "endpoints": connect, "retry": fast_retry() });
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    #[test]
    fn configs_are_valid_zenoh_and_keep_loopback() {
        let listen = ["tcp/0.0.0.0:7451".to_owned()];
        let connect = ["tcp/10.77.0.2:7451".to_owned()];
        let router = router(7450, &listen, &connect);
        assert_eq!(router["listen"]["endpoints"][0], "tcp/127.0.0.1:7450");
        assert_eq!(router["connect"]["endpoints"][0], "tcp/10.77.0.2:7451");
        let agent = agent(7450, &listen, &[]);
        assert_eq!(agent["listen"]["endpoints"][1], "tcp/0.0.0.0:7451");
        let mut peer = zenoh_config::peer(7450);
        across_machines(&mut peer);
        assert_eq!(peer["listen"]["endpoints"][0], "tcp/0.0.0.0:0");
        assert_eq!(
            agent["transport"]["unicast"]["accept_pending"],
            zenoh_config::ACCEPT_PENDING
        );
        assert_eq!(agent["transport"]["link"]["tx"]["lease"], 2000);
        for config in [router, agent, peer] {
            zenoh_config::to_config(&config).unwrap();
        }
    }
}
