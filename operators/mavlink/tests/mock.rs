//! The mavlink operator in this process over real Zenoh, driven as a flow drives it (commands
//! on its `command` input from an SDK node, whose clock it follows and whose commands it admits
//! as fresh; the `estop` verbs asked as `hitl-flow estop` asks them), against
//! `tests/mavlink_peer_mock.py`: a MAVLink 2 autopilot written with pymavlink, which decodes
//! every message the operator sends (never the crate that encoded it) and prints it as one JSON
//! line, read here in order. (In a flow only the arbiter may command a vehicle, DF014; here the
//! test is the arbiter.) The flows without commands run with the real binary: `tests/mavlink.rs`.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    collections::BTreeMap,
    io::{BufRead, BufReader},
    net::{TcpListener, UdpSocket},
    path::PathBuf,
    process::{Child, Command, Stdio},
    sync::{
        atomic::{AtomicBool, AtomicU64, Ordering},
        mpsc, Arc, Mutex,
    },
    time::{Duration, Instant},
};

use hitl_op_mavlink::Mavlink;
use hitl_schemas::{ControlSource, FlightMode, VehicleCommand, VehicleState, Velocity};
use hitl_sdk::{
    keys,
    wiring::{InputWiring, OutputWiring, Wiring},
    InputMode, Node, Operator, Rate, RunningFlag,
};
use serde_json::{json, Value};
use zenoh::{Session, Wait};

const WAIT: Duration = Duration::from_secs(60);

fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// The project's Python (`scripts/setup` makes it), with pymavlink.
fn python() -> PathBuf {
    std::env::var_os("HITL_PYTHON").map_or_else(|| repo().join(".venv/bin/python"), PathBuf::from)
}

fn free_tcp_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The mock autopilot; its JSON lines, in order. Killed when dropped.
struct Mock {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<Value>,
}

impl Mock {
    fn start(udp_port: u16, autopilot: &str, more: &[&str]) -> Mock {
        let mut child = Command::new(python())
            .arg(repo().join("tests/mavlink_peer_mock.py"))
            .args(["--url", &format!("udpout:127.0.0.1:{udp_port}")])
            .args(["--autopilot", autopilot])
            .args(more)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .spawn()
            .expect("python with pymavlink (scripts/setup)");
        let stdout = child.stdout.take().unwrap();
        // Bounded far above a test's output; a full one would stall the mock, not lose lines.
        let (tx, lines) = mpsc::sync_channel(1 << 20);
        std::thread::Builder::new()
            .name("mock-output".into())
            .spawn(move || {
                for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                    if tx.send(line).is_err() {
                        return;
                    }
                }
            })
            .unwrap();
        let mut mock = Mock {
            child,
            lines,
            seen: Vec::new(),
        };
        mock.until("the mock's start", |v| v["event"] == "started");
        mock
    }

    /// Reads lines until one satisfies `want`; returns it.
    fn until(&mut self, what: &str, want: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + WAIT;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let line = self.lines.recv_timeout(left).unwrap_or_else(|e| {
                panic!(
                    "no {what} from the mock ({e}); last seen {:#?}",
                    self.tail()
                )
            });
            let Ok(value) = serde_json::from_str::<Value>(&line) else {
                panic!("the mock printed a line that is not JSON: {line}");
            };
            self.seen.push(value.clone());
            if want(&value) {
                return value;
            }
        }
    }

    /// Reads lines until `n` of them satisfied `want`.
    fn count(&mut self, what: &str, n: usize, want: impl Fn(&Value) -> bool) {
        for _ in 0..n {
            self.until(what, &want);
        }
    }

    fn tail(&self) -> &[Value] {
        &self.seen[self.seen.len().saturating_sub(40)..]
    }
}

impl Drop for Mock {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn is_command(v: &Value, name: &str) -> bool {
    v["rx"] == "COMMAND_LONG" && v["command"] == name
}

fn is_setpoint(v: &Value) -> bool {
    v["rx"] == "SET_POSITION_TARGET_LOCAL_NED"
}

fn f(v: &Value, field: &str) -> f64 {
    v[field]
        .as_f64()
        .unwrap_or_else(|| panic!("{field} in {v}"))
}

fn position(log: &[Value], what: &str, want: impl Fn(&Value) -> bool) -> usize {
    log.iter()
        .position(want)
        .unwrap_or_else(|| panic!("the mock never saw {what}: {log:#?}"))
}

fn zenoh_json(port: u16, listen: bool) -> Value {
    let endpoints = json!([format!("tcp/127.0.0.1:{port}")]);
    let side = if listen { "listen" } else { "connect" };
    json!({ "mode": "peer", side: { "endpoints": endpoints },
            "scouting": { "multicast": { "enabled": false } } })
}

/// The vehicle operator, in a thread: `command` from `driver`, `state` and `imu` under `vehicle`.
fn start_vehicle(flow: &str, port: u16, params: Value) -> (RunningFlag, mpsc::Receiver<String>) {
    let output = |name: &str, r#type: &str| {
        (
            name.to_owned(),
            OutputWiring {
                key: keys::data(flow, "vehicle", name),
                r#type: Some(r#type.into()),
            },
        )
    };
    let wiring = Wiring {
        flow: flow.into(),
        operator: "vehicle".into(),
        inputs: BTreeMap::from([(
            "command".into(),
            InputWiring {
                key: keys::data(flow, "driver", "command"),
                r#type: Some("VehicleCommand".into()),
                mode: InputMode::Latest,
                queue: 1,
            },
        )]),
        outputs: BTreeMap::from([output("state", "VehicleState"), output("imu", "Imu")]),
        params,
        zenoh: zenoh_json(port, true),
    };
    let node = Node::from_wiring(wiring).unwrap();
    let params = node.params::<hitl_op_mavlink::Params>().unwrap();
    let config = Mavlink::configure(params, std::path::Path::new(".")).unwrap();
    let running = node.running_flag();
    let (ended_tx, ended) = mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("vehicle-under-test".into())
        .spawn(move || {
            let result =
                Mavlink::run(node, config).map_or_else(|e| e.to_string(), |()| "ok".into());
            let _ = ended_tx.send(result);
        })
        .unwrap();
    (running, ended)
}

/// Publishes its current command (if any) at 20 Hz, as the arbiter does.
struct Driver {
    command: Arc<Mutex<Option<VehicleCommand>>>,
    done: Arc<AtomicBool>,
    /// Commands sent so far.
    sent: Arc<AtomicU64>,
}

impl Driver {
    fn start(flow: &str, port: u16) -> Driver {
        let wiring = Wiring {
            flow: flow.into(),
            operator: "driver".into(),
            inputs: BTreeMap::new(),
            outputs: BTreeMap::from([(
                "command".to_owned(),
                OutputWiring {
                    key: keys::data(flow, "driver", "command"),
                    r#type: Some("VehicleCommand".into()),
                },
            )]),
            params: Value::Null,
            zenoh: zenoh_json(port, false),
        };
        let node = Node::from_wiring(wiring).unwrap();
        let command = Arc::new(Mutex::new(None::<VehicleCommand>));
        let done = Arc::new(AtomicBool::new(false));
        let sent = Arc::new(AtomicU64::new(0));
        let (current, stop, count) = (Arc::clone(&command), Arc::clone(&done), Arc::clone(&sent));
        std::thread::Builder::new()
            .name("test-driver".into())
            .spawn(move || {
                let mut output = node.output::<VehicleCommand>("command").unwrap();
                let mut rate = Rate::new(20.0).unwrap();
                while !stop.load(Ordering::Acquire) {
                    let now = current.lock().unwrap().clone();
                    if let Some(c) = now {
                        output.send(c).unwrap();
                        count.fetch_add(1, Ordering::AcqRel);
                    }
                    rate.sleep();
                }
            })
            .unwrap();
        Driver {
            command,
            done,
            sent,
        }
    }

    fn fly(&self, mode: FlightMode, velocity: Velocity) {
        *self.command.lock().unwrap() = Some(VehicleCommand {
            mode,
            velocity,
            source: ControlSource::Script,
            ..VehicleCommand::default()
        });
    }

    fn silence(&self) {
        *self.command.lock().unwrap() = None;
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Release);
    }
}

type States = mpsc::Receiver<VehicleState>;

fn watch_state(session: &Session, flow: &str) -> (States, zenoh::pubsub::Subscriber<()>) {
    let (tx, states) = mpsc::sync_channel(1 << 16);
    let subscriber = session
        .declare_subscriber(keys::data(flow, "vehicle", "state"))
        .callback(move |s| {
            let _ = tx.try_send(hitl_schemas::decode(&s.payload().to_bytes()).unwrap());
        })
        .wait()
        .unwrap();
    (states, subscriber)
}

fn until_state(states: &States, what: &str, want: impl Fn(&VehicleState) -> bool) -> VehicleState {
    let deadline = Instant::now() + WAIT;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let state = states
            .recv_timeout(left)
            .unwrap_or_else(|e| panic!("no state {what}: {e}"));
        if want(&state) {
            return state;
        }
    }
}

const VELOCITY: Velocity = Velocity {
    vx_m_s: 1.0,
    vy_m_s: 0.5,
    vz_m_s: 0.0,
    yaw_rate_rad_s: 0.2,
};

/// A flight on its way: the vehicle, the mock, a driver and the vehicle's state.
struct Flight {
    running: RunningFlag,
    ended: mpsc::Receiver<String>,
    mock: Mock,
    driver: Driver,
    states: States,
    session: Session,
    flow: String,
    /// The driver's count of commands when it turned to velocity.
    velocity_from: u64,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

fn start(name: &str, autopilot: &str, params: Value) -> Flight {
    start_with(name, autopilot, params, &[])
}

fn start_with(name: &str, autopilot: &str, params: Value, mock: &[&str]) -> Flight {
    hitl_sdk::init_logging();
    let flow = format!("mavlink-{name}-{}", std::process::id());
    let (port, udp) = (free_tcp_port(), free_udp_port());
    let mut all = json!({ "url": format!("udpin:127.0.0.1:{udp}"), "takeoff_alt_m": 1.5,
                          "connect_timeout_s": 30.0 });
    all.as_object_mut()
        .unwrap()
        .extend(params.as_object().unwrap().clone());
    let (running, ended) = start_vehicle(&flow, port, all);
    let config = zenoh::Config::from_json5(&zenoh_json(port, false).to_string()).unwrap();
    let session = zenoh::open(config).wait().unwrap();
    let (states, subscriber) = watch_state(&session, &flow);
    let driver = Driver::start(&flow, port);
    let mock = Mock::start(udp, autopilot, mock);
    Flight {
        running,
        ended,
        mock,
        driver,
        states,
        session,
        flow,
        velocity_from: 0,
        _subscriber: subscriber,
    }
}

impl Flight {
    /// TakingOff until airborne at the takeoff altitude, then velocity until `setpoints`
    /// velocity setpoints reached the mock.
    fn take_off_and_fly(&mut self, setpoints: usize) {
        self.driver.fly(FlightMode::TakingOff, Velocity::default());
        until_state(&self.states, "at the takeoff altitude", |s| {
            s.altitude_m >= 1.35
        });
        self.driver.fly(FlightMode::Velocity, VELOCITY);
        self.velocity_from = self.driver.sent.load(Ordering::Acquire);
        self.mock.count("velocity setpoints", setpoints, |v| {
            is_setpoint(v) && f(v, "vx") > 0.5
        });
    }

    fn ask(&self, verb: &str) -> Value {
        let replies = self
            .session
            .get(keys::control(&self.flow, "*", verb))
            .timeout(WAIT)
            .wait()
            .unwrap();
        let reply = replies.recv().expect("no answer");
        serde_json::from_slice(&reply.result().unwrap().payload().to_bytes()).unwrap()
    }

    fn stop(self) {
        self.running.stop();
        assert_eq!(self.ended.recv_timeout(WAIT).unwrap(), "ok");
    }
}

#[test]
fn ardupilot_is_guided_armed_taken_off_flown_by_velocity_and_landed() {
    let mut flight = start(
        "fly",
        "ardupilot",
        json!({ "allow_arm": true, "land_timeout_s": 3.0 }),
    );
    flight.take_off_and_fly(30);
    let velocity_commands = (
        flight.velocity_from,
        flight.driver.sent.load(Ordering::Acquire),
    );
    flight.driver.fly(FlightMode::Landing, Velocity::default());
    until_state(&flight.states, "landing", |s| s.mode == FlightMode::Landing);
    let landed = until_state(&flight.states, "landed", |s| s.mode == FlightMode::Landed);
    assert_eq!(landed.last_command_source, ControlSource::Script);
    assert!(landed.command_stamp_ns > 0 && landed.command_handled_ns >= landed.command_stamp_ns);
    flight.mock.until("the landing's disarm", |v| {
        v["event"] == "disarmed" && v["why"] == "landed"
    });
    let log = flight.mock.seen.clone();

    // Everything the operator sent came from its own system id, as MAVLink 2, and decoded.
    let received: Vec<&Value> = log.iter().filter(|v| v["rx"].is_string()).collect();
    assert!(
        received
            .iter()
            .all(|v| v["src_system"] == 255 && v["mavlink2"] == true),
        "{received:#?}"
    );
    assert!(!received.iter().any(|v| v["rx"] == "BAD_DATA"));
    assert!(received
        .iter()
        .any(|v| v["rx"] == "HEARTBEAT" && v["type"] == 6));
    // The guided timeout was read before the takeoff.
    let param = position(&log, "GUID_TIMEOUT read", |v| {
        v["rx"] == "PARAM_REQUEST_READ" && v["param_id"] == "GUID_TIMEOUT"
    });

    // GUIDED, then armed, then NAV_TAKEOFF to the takeoff altitude; then velocity; then NAV_LAND.
    let guided = position(&log, "GUIDED", |v| {
        is_command(v, "MAV_CMD_DO_SET_MODE") && f(v, "param2") == 4.0
    });
    let arm = position(&log, "an arm", |v| {
        is_command(v, "MAV_CMD_COMPONENT_ARM_DISARM") && f(v, "param1") == 1.0
    });
    let takeoff = position(&log, "NAV_TAKEOFF", |v| {
        is_command(v, "MAV_CMD_NAV_TAKEOFF")
    });
    assert!(
        (f(&log[takeoff], "param7") - 1.5).abs() < 1e-6,
        "{}",
        log[takeoff]
    );
    let in_air = position(&log, "airborne", |v| {
        v["event"] == "landed_state" && v["state"] == "MAV_LANDED_STATE_IN_AIR"
    });
    let first_velocity = position(&log, "a velocity setpoint", |v| {
        is_setpoint(v) && f(v, "vx") > 0.5
    });
    let land = position(&log, "NAV_LAND", |v| is_command(v, "MAV_CMD_NAV_LAND"));
    let disarmed = log.len() - 1;
    assert!(
        param < guided && guided < arm && arm < takeoff && takeoff < in_air,
        "{param} {guided} {arm} {takeoff} {in_air}"
    );
    assert!(
        takeoff < first_velocity && first_velocity < land && in_air < land && land < disarmed,
        "{takeoff} {first_velocity} {in_air} {land} {disarmed}"
    );
    // No setpoint before the takeoff (ArduPilot takes off on NAV_TAKEOFF, not on setpoints).
    assert!(!log[..takeoff].iter().any(is_setpoint));

    // Each velocity setpoint: FLU (1, 0.5, 0, yaw 0.2) as FRD in BODY_NED, velocity-only mask.
    let setpoints: Vec<&Value> = log[first_velocity..land]
        .iter()
        .filter(|v| is_setpoint(v))
        .collect();
    assert!(setpoints.len() >= 30, "{} setpoints", setpoints.len());
    for s in &setpoints {
        assert_eq!(s["type_mask"], 1479, "{s}");
        assert_eq!(s["coordinate_frame"], 8, "BODY_NED: {s}");
        assert_eq!(
            (&s["target_system"], &s["target_component"]),
            (&json!(1), &json!(1))
        );
        assert!(
            (f(s, "vx") - 1.0).abs() < 1e-6 && (f(s, "vy") + 0.5).abs() < 1e-6,
            "{s}"
        );
        assert!(
            f(s, "vz") == 0.0 && (f(s, "yaw_rate") + 0.2).abs() < 1e-6,
            "{s}"
        );
    }
    // The intervals as pymavlink received them are reported, not asserted.
    let mut intervals_ms: Vec<f64> = setpoints
        .windows(2)
        .map(|w| (f(w[1], "t_ns") - f(w[0], "t_ns")) / 1e6)
        .collect();
    intervals_ms.sort_by(f64::total_cmp);
    let p = |q: f64| intervals_ms[((intervals_ms.len() - 1) as f64 * q).round() as usize];
    eprintln!(
        "setpoint intervals at the mock: {} setpoints, median {:.1} ms, p99 {:.1} ms, max {:.1} ms",
        setpoints.len(),
        p(0.5),
        p(0.99),
        p(1.0)
    );
    // How many setpoints there are beside the commands is the scheduler's to say (the timer
    // fills every gap a late command leaves, and a loaded CI machine leaves many): reported, not
    // asserted. What holds whatever the timing is asserted above: every setpoint carries the
    // commanded velocity in the right frame.
    let commands = velocity_commands.1 - velocity_commands.0;
    eprintln!(
        "{} setpoints for {commands} velocity commands",
        setpoints.len()
    );
    // Flown by setpoints all along: the autopilot's own guided timeout never fired.
    assert!(!log
        .iter()
        .any(|v| v["event"] == "guid_timeout" || v["event"] == "terminated"));
    // One arm, one takeoff: each taken up at once.
    let count = |name: &str| log.iter().filter(|v| is_command(v, name)).count();
    assert_eq!(count("MAV_CMD_COMPONENT_ARM_DISARM"), 1);
    assert_eq!(count("MAV_CMD_NAV_TAKEOFF"), 1);
    flight.stop();
}

#[test]
fn commands_that_stop_hover_then_land() {
    let mut flight = start(
        "silence",
        "ardupilot",
        json!({ "allow_arm": true, "command_timeout_s": 0.5, "land_timeout_s": 2.0 }),
    );
    flight.take_off_and_fly(20);
    flight.driver.silence();
    let hovering = until_state(&flight.states, "hovering by the watchdog", |s| {
        s.watchdog_active
    });
    assert_eq!(hovering.mode, FlightMode::Hover);
    flight
        .mock
        .until("NAV_LAND", |v| is_command(v, "MAV_CMD_NAV_LAND"));
    until_state(&flight.states, "landed", |s| s.mode == FlightMode::Landed);
    flight
        .mock
        .until("the landing's disarm", |v| v["event"] == "disarmed");
    let log = flight.mock.seen.clone();
    let last_velocity = log
        .iter()
        .rposition(|v| is_setpoint(v) && f(v, "vx") > 0.5)
        .unwrap();
    let land = position(&log, "NAV_LAND", |v| is_command(v, "MAV_CMD_NAV_LAND"));
    assert!(last_velocity < land);
    // Between the last command's setpoints and NAV_LAND: zero-velocity setpoints (the hover),
    // streamed, so the autopilot's own guided timeout never fires; after it none at all.
    let hover: Vec<&Value> = log[last_velocity + 1..land]
        .iter()
        .filter(|v| is_setpoint(v))
        .collect();
    assert!(hover.len() >= 10, "{} hover setpoints", hover.len());
    for s in &hover {
        for field in ["vx", "vy", "vz", "yaw_rate"] {
            assert!(f(s, field).abs() < 1e-9, "{s}");
        }
    }
    assert!(!log[land..].iter().any(is_setpoint));
    assert!(!log.iter().any(|v| v["event"] == "guid_timeout"));
    flight.stop();
}

#[test]
fn without_allow_arm_a_disarmed_vehicle_stays_on_the_ground() {
    let mut flight = start("no-arm", "ardupilot", json!({}));
    flight
        .driver
        .fly(FlightMode::TakingOff, Velocity::default());
    flight
        .mock
        .until("GUIDED", |v| v["event"] == "mode" && v["custom_mode"] == 4);
    // Three more of the driver's heartbeats (one a second) of takeoff requests: still nothing
    // arms it.
    flight
        .mock
        .count("GCS heartbeats", 3, |v| v["rx"] == "HEARTBEAT");
    let state = until_state(&flight.states, "taking off", |s| {
        s.mode == FlightMode::TakingOff
    });
    assert!(state.altitude_m.abs() < 1e-6, "{state:?}");
    let log = &flight.mock.seen;
    assert!(!log
        .iter()
        .any(|v| is_command(v, "MAV_CMD_COMPONENT_ARM_DISARM")));
    assert!(!log.iter().any(|v| is_command(v, "MAV_CMD_NAV_TAKEOFF")));
    assert!(!log.iter().any(|v| v["event"] == "armed"));
    flight.stop();
}

#[test]
fn estop_lands_and_holds_until_reset() {
    let mut flight = start("estop", "ardupilot", json!({ "allow_arm": true }));
    flight.take_off_and_fly(10);
    let reply = flight.ask(keys::ESTOP);
    assert_eq!(
        (&reply["ok"], &reply["state"]),
        (&json!(true), &json!("e_stop")),
        "{reply}"
    );
    flight
        .mock
        .until("NAV_LAND", |v| is_command(v, "MAV_CMD_NAV_LAND"));
    // The driver keeps sending velocity: none reaches the vehicle any more.
    flight
        .mock
        .until("the landing's disarm", |v| v["event"] == "disarmed");
    let land = position(&flight.mock.seen, "NAV_LAND", |v| {
        is_command(v, "MAV_CMD_NAV_LAND")
    });
    assert!(!flight.mock.seen[land..].iter().any(is_setpoint));
    until_state(&flight.states, "landed", |s| s.mode == FlightMode::Landed);
    // Landed: a reset is accepted.
    let reply = flight.ask(keys::ESTOP_RESET);
    assert_eq!(
        (&reply["ok"], &reply["state"]),
        (&json!(true), &json!("normal")),
        "{reply}"
    );
    flight.stop();
}

#[test]
fn px4_streams_setpoints_then_offboard_then_arms_climbs_and_lands_when_stopped() {
    let mut flight = start("px4", "px4", json!({ "allow_arm": true }));
    flight.take_off_and_fly(10);
    // Stopped mid-air (the flow shutting down): NAV_LAND before the operator ends.
    flight.running.stop();
    assert_eq!(flight.ended.recv_timeout(WAIT).unwrap(), "ok");
    flight
        .mock
        .until("NAV_LAND", |v| is_command(v, "MAV_CMD_NAV_LAND"));
    flight.mock.until("AUTO.LAND", |v| {
        v["event"] == "mode" && v["why"] == "nav_land"
    });
    let log = flight.mock.seen.clone();
    let param = position(&log, "COM_OF_LOSS_T read", |v| {
        v["rx"] == "PARAM_REQUEST_READ" && v["param_id"] == "COM_OF_LOSS_T"
    });
    let first_setpoint = position(&log, "a setpoint", is_setpoint);
    // OFFBOARD (main mode 6, sub 0) accepted: setpoints were streaming before it.
    let offboard = position(&log, "OFFBOARD", |v| {
        is_command(v, "MAV_CMD_DO_SET_MODE") && f(v, "param2") == 6.0 && f(v, "param3") == 0.0
    });
    let accepted = position(&log, "OFFBOARD accepted", |v| {
        v["event"] == "mode" && v["custom_mode"] == 6 << 16
    });
    let arm = position(&log, "an arm", |v| {
        is_command(v, "MAV_CMD_COMPONENT_ARM_DISARM") && f(v, "param1") == 1.0
    });
    let climb = position(&log, "a climb setpoint", |v| {
        is_setpoint(v) && f(v, "vz") < 0.0
    });
    let velocity = position(&log, "a velocity setpoint", |v| {
        is_setpoint(v) && f(v, "vx") > 0.5
    });
    let land = position(&log, "NAV_LAND", |v| is_command(v, "MAV_CMD_NAV_LAND"));
    assert!(
        param < offboard && first_setpoint < offboard && offboard < accepted,
        "{param} {first_setpoint} {offboard} {accepted}"
    );
    assert!(accepted < arm && arm < climb && climb < velocity && velocity < land);
    // A second of setpoints before OFFBOARD was asked (20 at 20 Hz; the ticks a loaded machine
    // skips aside).
    let before = log[..offboard].iter().filter(|v| is_setpoint(v)).count();
    assert!(before >= 10, "{before} setpoints before OFFBOARD");
    // No NAV_TAKEOFF on PX4 (the climb is by setpoints), and never refused OFFBOARD.
    assert!(!log.iter().any(|v| is_command(v, "MAV_CMD_NAV_TAKEOFF")));
    assert!(!log
        .iter()
        .any(|v| v["event"] == "ack" && v["result"] != "MAV_RESULT_ACCEPTED"));
    assert!(!log.iter().any(|v| v["why"] == "offboard_loss"));
}

#[test]
fn a_pilot_who_takes_the_vehicle_on_the_rc_link_is_never_fought() {
    let mut flight = start_with(
        "takeover",
        "ardupilot",
        json!({ "allow_arm": true, "command_timeout_s": 0.5, "land_timeout_s": 2.0 }),
        &["--takeover-after", "20"],
    );
    flight.take_off_and_fly(20);
    flight
        .mock
        .until("the RC takeover", |v| v["why"] == "rc_takeover");
    let takeover = flight.mock.seen.len() - 1;
    // The driver keeps sending velocity commands, then stops: neither moves the vehicle now.
    let state = until_state(&flight.states, "let go", |s| s.mode == FlightMode::Hover);
    assert!(!state.watchdog_active, "{state:?}");
    flight
        .mock
        .count("GCS heartbeats", 2, |v| v["rx"] == "HEARTBEAT");
    flight.driver.silence();
    flight
        .mock
        .count("GCS heartbeats", 3, |v| v["rx"] == "HEARTBEAT");
    let after = &flight.mock.seen[takeover..];
    // What was already on its way when the mode changed (the next heartbeat tells the driver),
    // then nothing: no setpoint, no mode change back, no NAV_LAND from the watchdog.
    let first_beat = position(after, "a GCS heartbeat", |v| v["rx"] == "HEARTBEAT");
    let late = after[..first_beat]
        .iter()
        .filter(|v| is_setpoint(v))
        .count();
    assert!(late <= 20, "{late} setpoints after the takeover");
    let last_setpoint = after.iter().rposition(is_setpoint).unwrap_or(0);
    let acted: Vec<&Value> = after
        .iter()
        .filter(|v| v["rx"] == "COMMAND_LONG" && v["command"] != "MAV_CMD_SET_MESSAGE_INTERVAL")
        .collect();
    assert!(acted.is_empty(), "{acted:#?}");
    let beats_after_last = after[last_setpoint..]
        .iter()
        .filter(|v| v["rx"] == "HEARTBEAT")
        .count();
    assert!(beats_after_last >= 4, "setpoints went on: {after:#?}");
    flight.stop();
}
