//! The operators' Zenoh configuration: a `zenoh:` section is merged over the default peer setup,
//! and `--zenoh-config FILE` replaces it.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{process::Command, time::Duration};

use hitl_flow_e2e::*;

fn wiring_of(print_env: &str, operator: &str) -> serde_json::Value {
    let block = print_env
        .split("# ")
        .find(|b| b.starts_with(&format!("{operator}\n")))
        .unwrap();
    let json = block
        .split_once("HITL_NODE='")
        .unwrap()
        .1
        .split_once("' ")
        .unwrap()
        .0;
    serde_json::from_str(json).unwrap()
}

#[test]
fn zenoh_section_is_merged_over_the_default_peer_configuration() {
    let dir = temp_dir("zenoh-section");
    let file = write(
        &dir,
        "flow.yaml",
        "\
name: merged
zenoh:
  transport: { link: { tx: { lease: 1500 } } }
operators:
  ticker: { op: ticker }
",
    );
    let output = Command::new(bin())
        .args(["up", "--print-env", "--port", "7999"])
        .arg(&file)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&output.stdout);
    let zenoh = &wiring_of(&text, "ticker")["zenoh"];
    assert_eq!(zenoh["transport"]["link"]["tx"]["lease"], 1500, "{text}");
    assert_eq!(zenoh["mode"], "peer", "defaults stay: {text}");
    assert_eq!(
        zenoh["connect"]["endpoints"][0], "tcp/127.0.0.1:7999",
        "{text}"
    );
    assert_eq!(zenoh["scouting"]["multicast"]["enabled"], false, "{text}");
    // The transport limits (docs/security.md) stay beside the merged lease.
    let unicast = &zenoh["transport"]["unicast"];
    assert_eq!(unicast["accept_pending"], 512, "{text}");
    assert_eq!(unicast["accept_timeout"], 5000, "{text}");
    assert_eq!(
        zenoh["transport"]["link"]["rx"]["max_message_size"],
        264 << 20,
        "{text}"
    );
}

#[test]
fn zenoh_config_file_replaces_the_operators_configuration_and_the_flow_runs() {
    let dir = temp_dir("zenoh-file");
    let port = free_port();
    // A whole configuration in JSON5, as Zenoh users write it (comments, unquoted keys).
    let config = write(
        &dir,
        "zenoh.json5",
        &format!(
            "{{
  // operators join the flow's router and listen on an ephemeral port
  mode: 'peer',
  connect: {{ endpoints: ['tcp/127.0.0.1:{port}'] }},
  listen: {{ endpoints: ['tcp/127.0.0.1:0'] }},
  scouting: {{ multicast: {{ enabled: false }} }},
}}"
        ),
    );
    let file = write(
        &dir,
        "flow.yaml",
        "\
name: from-file
operators:
  ticker: { op: ticker, params: { rate_hz: 200, count: 50 } }
  sink: { op: sink, inputs: { tick: ticker/tick }, params: { expect: 50 } }
",
    );
    let mut up = Running::start_on(
        port,
        &[
            "up",
            file.to_str().unwrap(),
            "--zenoh-config",
            config.to_str().unwrap(),
            "--until",
            "sink",
            "--timeout",
            "60",
        ],
    );
    let status = up.wait_exit(Duration::from_secs(90));
    let output = up.output();
    assert!(
        output.contains("done: received 50 ticks in order"),
        "{output}"
    );
    assert!(status.success(), "{status}\n{output}");
}

#[test]
fn an_invalid_zenoh_config_file_is_reported_by_name() {
    let dir = temp_dir("zenoh-bad");
    let config = write(&dir, "broken.json5", "{ mode: 'peer', connect: ");
    let output = Command::new(bin())
        .args(["up", "--zenoh-config", config.to_str().unwrap()])
        .arg(repo().join("dataflows/example.yaml"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("broken.json5: not a valid Zenoh configuration"),
        "{stderr}"
    );
}
