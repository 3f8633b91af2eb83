//! `ps`, `topic echo` and `topic hz` against a live flow over real Zenoh.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{process::Command, time::Duration};

use hitl_flow_e2e::{events::UpEvents, *};

fn tool(port: u16, args: &[&str]) -> String {
    let output = Command::new(bin())
        .args(args)
        .env("HITL_ROUTER_PORT", port.to_string())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout).into_owned()
}

#[test]
fn tools_see_the_live_flow() {
    let example = repo().join("dataflows/example.yaml");
    let mut up = UpEvents::start(&["up", example.to_str().unwrap()]);
    // `ps` lists all three; the echo below waits for the relay's ticks itself.
    for op in ["ticker", "relay", "sink"] {
        up.ready(op, Duration::from_secs(15));
    }
    let port = up.port;

    let echo = tool(
        port,
        &["topic", "echo", "example/relay/tick", "--count", "3"],
    );
    let messages: Vec<serde_json::Value> = echo
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(messages.len(), 3, "{echo}");
    for pair in messages.windows(2) {
        assert_eq!(pair[0]["type"], "Tick");
        assert_eq!(pair[0]["key"], "hitl/example/relay/tick");
        let (a, b) = (
            pair[0]["message"]["count"].as_u64().unwrap(),
            pair[1]["message"]["count"].as_u64().unwrap(),
        );
        assert_eq!(b, a + 1, "{echo}");
    }

    let ps = tool(port, &["ps", "--seconds", "1"]);
    for line in ["ticker", "relay", "sink"] {
        assert!(
            ps.lines()
                .any(|l| l.starts_with("example") && l.contains(line)),
            "{ps}"
        );
    }
    let rate_of = |op: &str| -> f64 {
        let line = ps
            .lines()
            .find(|l| l.contains(op) && l.contains("tick"))
            .unwrap();
        line.split_whitespace().last().unwrap().parse().unwrap()
    };
    // The example ticks at 100 Hz; a one-second window sees roughly that.
    assert!((50.0..150.0).contains(&rate_of("ticker")), "{ps}");

    let hz = tool(
        port,
        &["topic", "hz", "example/ticker/tick", "--count", "2"],
    );
    let last = hz.lines().last().unwrap();
    let rate: f64 = last
        .split(": ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((50.0..150.0).contains(&rate), "{hz}");

    // The same flow through an explicit endpoint, as a tool on another machine reaches it
    // (the port it would otherwise use points nowhere).
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let far = tool(
        free_port(),
        &["ps", "--seconds", "1", "--connect", &endpoint],
    );
    assert!(
        far.lines()
            .any(|l| l.starts_with("example") && l.contains("relay")),
        "{far}"
    );
    let echo = tool(
        free_port(),
        &[
            "topic",
            "echo",
            "example/relay/tick",
            "--count",
            "1",
            "--connect",
            &endpoint,
        ],
    );
    assert_eq!(echo.lines().count(), 1, "{echo}");
    let bad = Command::new(bin())
        .args(["ps", "--connect", "not an endpoint"])
        .output()
        .unwrap();
    let text = output_text(&bad);
    assert!(
        !bad.status.success() && text.contains("--connect not an endpoint"),
        "{text}"
    );

    up.signal(libc::SIGINT);
    assert!(up.wait_exit(Duration::from_secs(30)).success());
}

#[test]
fn topic_echo_elides_large_byte_fields_unless_asked() {
    let dir = temp_dir("echo-bytes");
    let file = write(
        &dir,
        "bytes.yaml",
        "\
name: bytes
operators:
  ticker: { op: ticker, params: { rate_hz: 50, payload_bytes: 100 } }
",
    );
    let mut up = UpEvents::start(&["up", file.to_str().unwrap()]);
    up.ready("ticker", Duration::from_secs(15));
    let short = tool(
        up.port,
        &["topic", "echo", "bytes/ticker/tick", "--count", "1"],
    );
    let short: serde_json::Value = serde_json::from_str(short.trim()).unwrap();
    assert_eq!(short["message"]["payload"], "<100 bytes>");
    let full = tool(
        up.port,
        &[
            "topic",
            "echo",
            "bytes/ticker/tick",
            "--count",
            "1",
            "--full",
        ],
    );
    let full: serde_json::Value = serde_json::from_str(full.trim()).unwrap();
    assert_eq!(full["message"]["payload"].as_array().unwrap().len(), 100);
    up.signal(libc::SIGINT);
    assert!(up.wait_exit(Duration::from_secs(30)).success());
}
