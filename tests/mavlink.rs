//! The mavlink operator in real flows (the `hitl-flow` binary built with `--features mavlink`;
//! `HITL_FLOW_BIN` may name it) against `tests/mavlink_peer_mock.py`, a MAVLink 2 autopilot
//! written with pymavlink: every message the operator sends is decoded by pymavlink (never by the
//! crate that encoded it) and printed by the mock as one JSON line, which these tests read in
//! order. Here: no heartbeat, telemetry only, heartbeat loss and a telemetry log. The commanded
//! flights (a flow may command a vehicle only through its arbiter) run the operator in-process:
//! `operators/mavlink/tests/mock.rs`.
//!
//! No SITL here: what is shown is that the messages are what the MAVLink spec and the autopilots'
//! documentation say, against a vehicle model of our own (docs/devices/mavlink.md).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{net::UdpSocket, path::Path, process::Command, sync::mpsc, time::Duration};

use hitl_flow_e2e::*;
use serde_json::Value;
use zenoh::Wait;

const WAIT: Duration = Duration::from_secs(60);

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The mock autopilot, sending to the operator's `udpin` port.
fn mock(port: u16, autopilot: &str, more: &[&str]) -> Collected {
    mock_at(&format!("udpout:127.0.0.1:{port}"), autopilot, more)
}

/// The mock autopilot on a pymavlink address.
fn mock_at(url: &str, autopilot: &str, more: &[&str]) -> Collected {
    let script = repo().join("tests/mavlink_peer_mock.py");
    let mut command = Command::new(python());
    command
        .arg(script)
        .args(["--url", url])
        .args(["--autopilot", autopilot])
        .args(more);
    let mut mock = Collected::spawn(&mut command, "mock");
    mock.wait_for("\"event\": \"started\"", WAIT);
    mock
}

/// A flow of the vehicle alone (commands come only from an arbiter: a flow without one cannot
/// wire them, DF014; the commanded flights are `operators/mavlink/tests/mock.rs`).
fn flow(dir: &Path, port: u16, vehicle_params: &str) -> String {
    flow_at(dir, &format!("udpin:127.0.0.1:{port}"), vehicle_params)
}

fn flow_at(dir: &Path, url: &str, vehicle_params: &str) -> String {
    // A loaded CI machine may take a while to start Python: wait long for the mock's heartbeat.
    let vehicle_params = if vehicle_params.contains("connect_timeout_s") {
        vehicle_params.to_owned()
    } else {
        format!("connect_timeout_s: 30, {vehicle_params}")
    };
    let text = format!(
        "\
name: mavlink-mock
operators:
  vehicle:
    op: mavlink
    critical: true
    params: {{ url: \"{url}\", {vehicle_params} }}
"
    );
    write(dir, "flow.yaml", &text).display().to_string()
}

/// The mock's JSON lines: what it received (`rx`) and what it did (`event`), in order.
fn log(mock: &Collected) -> Vec<Value> {
    mock.seen
        .iter()
        .filter_map(|line| serde_json::from_str::<Value>(line).ok())
        .collect()
}

#[test]
fn no_heartbeat_is_one_line_and_exit_1() {
    let dir = temp_dir("mavlink-silent-port");
    let port = free_udp_port();
    let file = flow(&dir, port, "connect_timeout_s: 1.0");
    let mut up = Running::start(&["up", &file]);
    let status = up.wait_exit(WAIT);
    let output = up.output();
    assert!(!status.success(), "{output}");
    let lines: Vec<&str> = output
        .lines()
        .filter(|l| l.contains("no HEARTBEAT from a vehicle"))
        .collect();
    assert_eq!(lines.len(), 1, "{output}");
    assert!(lines[0].contains("ERROR") && lines[0].contains(&format!("udpin:127.0.0.1:{port}")));
    assert!(lines[0].contains("within 1.0 s"), "{}", lines[0]);
    assert!(output.contains("'vehicle' exited with code 1"), "{output}");
}

#[test]
fn a_serial_port_that_is_not_there_is_one_line_and_exit_1() {
    let dir = temp_dir("mavlink-no-serial");
    let text = "\
name: mavlink-mock
operators:
  vehicle:
    op: mavlink
    critical: true
    params: { url: \"serial:/dev/ttyHITLNONE0:57600\" }
";
    let file = write(&dir, "flow.yaml", text).display().to_string();
    let mut up = Running::start(&["up", &file]);
    let status = up.wait_exit(WAIT);
    let output = up.output();
    assert!(!status.success(), "{output}");
    let lines: Vec<&str> = output
        .lines()
        .filter(|l| l.contains("cannot open serial:/dev/ttyHITLNONE0:57600"))
        .collect();
    assert_eq!(lines.len(), 1, "{output}");
    assert!(lines[0].contains("ERROR"), "{}", lines[0]);
    assert!(output.contains("'vehicle' exited with code 1"), "{output}");
}

#[test]
fn telemetry_only_publishes_imu_and_state_and_sends_nothing_that_moves() {
    let dir = temp_dir("mavlink-telemetry");
    let port = free_udp_port();
    let file = flow(&dir, port, "commands: false, imu_hz: 50");
    let mut up = Running::start(&["up", &file]);
    up.wait_for("telemetry only", WAIT);
    let watcher = client(up.port);
    let (imu_tx, imus) = mpsc::sync_channel(1024);
    let _imu = watcher
        .declare_subscriber("hitl/mavlink-mock/vehicle/imu")
        .callback(move |s| {
            let imu: hitl_schemas::Imu = hitl_schemas::decode(&s.payload().to_bytes()).unwrap();
            let _ = imu_tx.try_send(imu);
        })
        .wait()
        .unwrap();
    let (state_tx, states) = mpsc::sync_channel(1024);
    let _state = watcher
        .declare_subscriber("hitl/mavlink-mock/vehicle/state")
        .callback(move |s| {
            let state: hitl_schemas::VehicleState =
                hitl_schemas::decode(&s.payload().to_bytes()).unwrap();
            let _ = state_tx.try_send(state);
        })
        .wait()
        .unwrap();
    let mut mock = mock(port, "px4", &[]);
    up.wait_for("found PX4 system 1 component 1", WAIT);
    // The IMU at rest: gravity up in FLU, the mock's FRD gyro z (0 at rest) as is.
    let mut seqs = Vec::new();
    for _ in 0..20 {
        let imu = imus.recv_timeout(WAIT).expect("imu");
        assert!((imu.accel_m_s2[2] - 9.80665).abs() < 1e-3, "{imu:?}");
        assert!(
            imu.accel_m_s2[0].abs() < 1e-6 && imu.accel_m_s2[1].abs() < 1e-6,
            "{imu:?}"
        );
        seqs.push(imu.header.seq);
    }
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "{seqs:?}");
    let state = states.recv_timeout(WAIT).expect("state");
    assert_eq!(state.mode, hitl_schemas::FlightMode::Landed);
    assert!((state.battery_fraction - 0.87).abs() < 1e-6, "{state:?}");
    // The IMU was asked at imu_hz; nothing that moves the vehicle was ever sent.
    mock.wait_for("\"param2\": 20000.0", WAIT);
    let log = log(&mock);
    for v in log.iter().filter(|v| v["rx"] == "COMMAND_LONG") {
        assert_eq!(v["command"], "MAV_CMD_SET_MESSAGE_INTERVAL", "{v}");
    }
    assert!(!log
        .iter()
        .any(|v| v["rx"] == "SET_POSITION_TARGET_LOCAL_NED"));
    assert!(!log.iter().any(|v| v["rx"] == "PARAM_REQUEST_READ"));
    // It cannot stop the vehicle, so it does not answer the e-stop as if it could.
    let replies = watcher
        .get("hitl/mavlink-mock/@ctl/vehicle/estop")
        .timeout(WAIT)
        .wait()
        .unwrap();
    assert!(
        replies.recv().is_err(),
        "a telemetry-only vehicle answered the e-stop"
    );
    up.signal(libc::SIGINT);
    assert!(up.wait_exit(WAIT).success(), "{}", up.output());
}

#[test]
fn heartbeat_lost_stops_state() {
    let dir = temp_dir("mavlink-lost");
    let port = free_udp_port();
    let file = flow(&dir, port, "commands: false");
    let mut up = Running::start(&["up", &file]);
    up.wait_for("telemetry only", WAIT);
    let watcher = client(up.port);
    let (state_tx, states) = mpsc::sync_channel(4096);
    let _state = watcher
        .declare_subscriber("hitl/mavlink-mock/vehicle/state")
        .callback(move |s| {
            let _ = state_tx.try_send(s.payload().to_bytes().len());
        })
        .wait()
        .unwrap();
    let mut mock = mock(port, "ardupilot", &["--heartbeats-for", "3"]);
    states
        .recv_timeout(WAIT)
        .expect("a state while the heartbeat is fresh");
    mock.wait_for("heartbeats_stopped", WAIT);
    up.wait_for("heartbeat lost", WAIT);
    // Once the loss is said, no more state (one in flight at most).
    while states.try_recv().is_ok() {}
    assert!(
        states.recv_timeout(Duration::from_secs(2)).is_err(),
        "state after the heartbeat was lost"
    );
    up.signal(libc::SIGINT);
    up.wait_exit(WAIT);
}

#[test]
fn a_telemetry_log_replays_every_imu_sample_pymavlink_counts() {
    let dir = temp_dir("mavlink-tlog");
    let tlog = dir.join("flight.tlog");
    let made = Command::new(python())
        .arg(repo().join("tests/python/mavlink_tlog.py"))
        .arg(&tlog)
        .arg("4")
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", output_text(&made));
    let counts: Value = serde_json::from_slice(&made.stdout).unwrap();
    let imu_count = counts["HIGHRES_IMU"].as_u64().unwrap();
    let total: u64 = counts
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(imu_count, 200, "{counts}");
    let text = format!(
        "\
name: mavlink-mock
operators:
  vehicle:
    op: mavlink
    params: {{ url: \"file:{}\", commands: false }}
",
        tlog.display()
    );
    let file = write(&dir, "flow.yaml", &text).display().to_string();
    let mut up = Running::start(&["up", &file]);
    up.wait_for("started 'vehicle'", WAIT);
    let watcher = client(up.port);
    let (imu_tx, imus) = mpsc::sync_channel(4096);
    let _imu = watcher
        .declare_subscriber("hitl/mavlink-mock/vehicle/imu")
        .callback(move |s| {
            let imu: hitl_schemas::Imu = hitl_schemas::decode(&s.payload().to_bytes()).unwrap();
            let _ = imu_tx.try_send(imu);
        })
        .wait()
        .unwrap();
    up.wait_for("end of the telemetry log", WAIT);
    let read = up.wait_for("MAVLink messages read", WAIT);
    assert!(
        read.contains(&format!("{total} MAVLink messages read, 0 unparsed")),
        "{read}"
    );
    let mut seen = Vec::new();
    while seen.len() < 200 {
        let imu = imus
            .recv_timeout(WAIT)
            .expect("an imu sample per HIGHRES_IMU");
        assert!((imu.accel_m_s2[2] - 9.80665).abs() < 1e-3, "{imu:?}");
        seen.push(imu.header.seq);
    }
    assert_eq!(seen, (0..200).collect::<Vec<u64>>());
    assert!(up.wait_exit(WAIT).success(), "{}", up.output());
}

#[test]
fn check_names_each_bad_param_once() {
    let dir = temp_dir("mavlink-check");
    for (params, field) in [
        ("url: \"udp:1.2.3.4:5\"", "url"),
        ("url: \"file:missing.tlog\"", "url"),
        (
            "url: \"udpin:0.0.0.0:14550\", setpoint_hz: 0",
            "setpoint_hz",
        ),
        (
            "url: \"udpin:0.0.0.0:14550\", land_timeout_s: 0.1",
            "land_timeout_s",
        ),
        (
            "url: \"udpin:0.0.0.0:14550\", limits: { vertical_m_s: 50 }",
            "limits.vertical_m_s",
        ),
        (
            "url: \"udpin:0.0.0.0:14550\", autopilot: betaflight",
            "autopilot",
        ),
    ] {
        let text = format!(
            "name: mavlink-check\noperators:\n  vehicle:\n    op: mavlink\n    params: {{ {params} }}\n"
        );
        let file = write(&dir, "flow.yaml", &text);
        let output = Command::new(bin())
            .arg("check")
            .arg(&file)
            .output()
            .unwrap();
        let text = output_text(&output);
        assert!(!output.status.success(), "{params}: {text}");
        let errors: Vec<&str> = text.lines().filter(|l| l.starts_with("error[")).collect();
        assert_eq!(errors.len(), 1, "{params}: {text}");
        assert!(
            errors[0].contains(&format!("param '{field}'")),
            "{params}: {text}"
        );
    }
    let ok = write(
        &dir,
        "ok.yaml",
        "name: mavlink-check\noperators:\n  vehicle:\n    op: mavlink\n    params: { url: \"udpin:0.0.0.0:14550\", commands: false }\n",
    );
    let output = Command::new(bin()).arg("check").arg(&ok).output().unwrap();
    assert!(output.status.success(), "{}", output_text(&output));
}

#[test]
fn a_tcp_link_that_drops_is_reconnected_and_state_resumes() {
    let dir = temp_dir("mavlink-tcp");
    let port = free_port();
    let file = flow_at(&dir, &format!("tcpout:127.0.0.1:{port}"), "commands: false");
    let mut up = Running::start(&["up", &file]);
    // Nobody listens yet: said once, retried.
    up.wait_for("; reconnecting", WAIT);
    let watcher = client(up.port);
    let (state_tx, states) = mpsc::sync_channel(4096);
    let _state = watcher
        .declare_subscriber("hitl/mavlink-mock/vehicle/state")
        .callback(move |s| {
            let _ = state_tx.try_send(s.payload().to_bytes().len());
        })
        .wait()
        .unwrap();
    let url = format!("tcpin:127.0.0.1:{port}");
    let first = mock_at(&url, "ardupilot", &[]);
    up.wait_for(&format!("link tcpout:127.0.0.1:{port}: connected"), WAIT);
    up.wait_for("found ArduPilot system 1 component 1", WAIT);
    states
        .recv_timeout(WAIT)
        .expect("state over the first connection");
    drop(first);
    up.wait_for("the peer closed the connection; reconnecting", WAIT);
    up.wait_for("heartbeat lost", WAIT);
    while states.try_recv().is_ok() {}
    let _second = mock_at(&url, "ardupilot", &[]);
    up.wait_for_new(&format!("link tcpout:127.0.0.1:{port}: connected"), WAIT);
    up.wait_for("heartbeat back", WAIT);
    states
        .recv_timeout(WAIT)
        .expect("state over the second connection");
    up.signal(libc::SIGINT);
    assert!(up.wait_exit(WAIT).success(), "{}", up.output());
}

#[test]
fn a_vehicle_that_keeps_1_hz_heartbeats_is_not_lost_every_second() {
    let dir = temp_dir("mavlink-slow-heartbeat");
    let port = free_udp_port();
    let file = flow(&dir, port, "commands: false, heartbeat_timeout_s: 1.0");
    let mut up = Running::start(&["up", &file]);
    up.wait_for("telemetry only", WAIT);
    let mut mock = mock(port, "ardupilot", &["--keep-heartbeat-rate"]);
    up.wait_for("found ArduPilot", WAIT);
    mock.wait_for("\"result\": \"MAV_RESULT_UNSUPPORTED\"", WAIT);
    let said = up.wait_for("the vehicle's HEARTBEAT comes every", WAIT);
    assert!(said.contains("not heartbeat_timeout_s (1.00 s)"), "{said}");
    // Five more of the driver's own heartbeats (one a second): never lost meanwhile.
    for _ in 0..5 {
        mock.wait_for_new("\"rx\": \"HEARTBEAT\"", WAIT);
    }
    let output = up.output();
    assert!(!output.contains("heartbeat lost"), "{output}");
    assert_eq!(
        output
            .matches("the vehicle's HEARTBEAT comes every")
            .count(),
        1
    );
    up.signal(libc::SIGINT);
    assert!(up.wait_exit(WAIT).success(), "{}", up.output());
}
