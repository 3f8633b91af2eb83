//! `topic list`, `info` and `pub` against a running flow over real Zenoh: the keys come from what
//! the operators declare (their `@ports` answers), a published message is what `topic echo`
//! prints, and a key only an arbiter may feed is refused.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    io::{BufRead, BufReader},
    process::{Command, Stdio},
    sync::mpsc,
    time::Duration,
};

use hitl_flow_e2e::{events::UpEvents, *};

const WAIT: Duration = Duration::from_secs(30);

fn tool(port: u16, args: &[&str]) -> (bool, String) {
    let output = Command::new(bin())
        .args(args)
        .args(["--port", &port.to_string()])
        .output()
        .unwrap();
    (output.status.success(), output_text(&output))
}

#[test]
fn list_info_and_pub_work_on_what_the_running_flow_declares() {
    let dir = temp_dir("topic");
    let flow = write(
        &dir,
        "topics.yaml",
        "name: topics-e2e
operators:
  ticker: { op: ticker, params: { rate_hz: 20 } }
  sink: { op: sink, inputs: { tick: ticker/tick } }
",
    );
    let port = free_port();
    let mut up = UpEvents::start_on(port, &["up", flow.to_str().unwrap()]);
    up.ready("ticker", WAIT);
    up.ready("sink", WAIT);

    let (ok, output) = tool(port, &["topic", "list", "topics-e2e", "--format", "json"]);
    assert!(ok, "{output}");
    let topics: serde_json::Value = serde_json::from_str(&output).unwrap();
    let tick = topics
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["key"] == "topics-e2e/ticker/tick")
        .unwrap_or_else(|| panic!("no tick key: {topics:#}"));
    assert_eq!(tick["type"], "Tick", "{tick:#}");
    assert_eq!(
        tick["publishers"],
        serde_json::json!(["ticker/tick"]),
        "{tick:#}"
    );
    assert_eq!(
        tick["subscribers"],
        serde_json::json!(["sink/tick"]),
        "{tick:#}"
    );
    assert!(tick["rate_hz"].as_f64().unwrap() > 0.0, "{tick:#}");

    // Another flow's name on the same router: nobody answers, and that is said.
    let (ok, output) = tool(port, &["topic", "list", "no-such-flow", "--window", "0"]);
    assert!(
        !ok && output.contains("no operator of flow 'no-such-flow' answered"),
        "{output}"
    );

    let (ok, output) = tool(
        port,
        &["topic", "info", "topics-e2e/ticker/tick", "--window", "0"],
    );
    assert!(ok, "{output}");
    assert!(output.contains("type:        Tick"), "{output}");
    assert!(output.contains("subscribers: sink/tick"), "{output}");

    // `pub` waits for echo's subscription (a matching event), so the one message is not lost.
    let mut echo = Command::new(bin())
        .args(["topic", "echo", "topics-e2e/tool/tick", "--count", "1"])
        .args(["--port", &port.to_string()])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = echo.stdout.take().unwrap();
    let (lines, received) = mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("echo-output".into())
        .spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                let _ = lines.send(line);
            }
        })
        .unwrap();
    let (ok, output) = tool(
        port,
        &[
            "topic",
            "pub",
            "topics-e2e/tool/tick",
            r#"{"count": 7}"#,
            "--type",
            "Tick",
            "--count",
            "1",
        ],
    );
    assert!(ok, "{output}");
    let line = received
        .recv_timeout(WAIT)
        .expect("topic echo printed nothing");
    let echoed: serde_json::Value = serde_json::from_str(&line).unwrap();
    assert_eq!(echoed["type"], "Tick", "{line}");
    assert_eq!(echoed["message"]["count"], 7, "{line}");
    assert_eq!(echoed["message"]["header"]["seq"], 0, "{line}");
    assert!(
        echoed["message"]["header"]["stream"].as_u64().unwrap() > 0,
        "{line}"
    );
    assert!(echo.wait().unwrap().success());

    // A key whose type differs from what the flow declares, and one only an arbiter may feed.
    let (ok, output) = tool(
        port,
        &[
            "topic",
            "pub",
            "topics-e2e/ticker/tick",
            "{}",
            "--type",
            "Pose",
            "--count",
            "1",
        ],
    );
    assert!(
        !ok && output.contains("the flow declares topics-e2e/ticker/tick as Tick"),
        "{output}"
    );
    let (ok, output) = tool(
        port,
        &[
            "topic",
            "pub",
            "topics-e2e/tool/command",
            "{}",
            "--type",
            "VehicleCommand",
            "--count",
            "1",
        ],
    );
    assert!(
        !ok && output.contains("only an arbiter may publish"),
        "{output}"
    );
    // JSON that is not the type's is named, never sent half-made.
    let (ok, output) = tool(
        port,
        &[
            "topic",
            "pub",
            "topics-e2e/tool/tick",
            r#"{"count": "many"}"#,
            "--type",
            "Tick",
            "--count",
            "1",
        ],
    );
    assert!(!ok && output.contains("cannot encode Tick"), "{output}");

    up.signal(libc::SIGINT);
    assert!(up.wait_exit(WAIT).success(), "{}", up.output());
}

#[test]
fn list_where_no_flow_runs_says_so() {
    let (ok, output) = tool(
        free_port(),
        &["topic", "list", "no-such-flow", "--window", "0"],
    );
    assert!(!ok, "{output}");
    assert!(
        output.contains("no flow found: nothing listens on 127.0.0.1"),
        "{output}"
    );
}

#[test]
fn a_python_operator_declares_its_ports_too() {
    let dir = temp_dir("topic-python");
    let text = python_doubler_flow("topics-python").replace("count: 400", "count: 100000");
    let flow = write(&dir, "flow.yaml", &text);
    let port = free_port();
    let mut up = UpEvents::start_on(port, &["up", flow.to_str().unwrap()]);
    up.ready("doubler", WAIT);
    let (ok, output) = tool(
        port,
        &[
            "topic",
            "list",
            "topics-python",
            "--window",
            "0",
            "--format",
            "json",
        ],
    );
    assert!(ok, "{output}");
    let topics: serde_json::Value = serde_json::from_str(&output).unwrap();
    let doubled = topics
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["key"] == "topics-python/doubler/tick")
        .unwrap_or_else(|| panic!("the Python operator's output is not listed: {topics:#}"));
    assert_eq!(doubled["publishers"], serde_json::json!(["doubler/tick"]));
    assert_eq!(doubled["subscribers"], serde_json::json!(["sink/tick"]));
    let input = topics
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["key"] == "topics-python/ticker/tick")
        .unwrap();
    assert_eq!(input["subscribers"], serde_json::json!(["doubler/tick"]));
    up.signal(libc::SIGINT);
    up.wait_exit(WAIT);
}
