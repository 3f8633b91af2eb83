//! The sim operator in this process over real Zenoh on loopback, driven like a flow drives it:
//! commands on its `command` input, the `estop` verb asked as `hitl-flow estop` asks it, the
//! vehicle watched through `state` and ground truth (`pose`).
//!
//! One flight: flown by commands → NaN commands are refused (the watchdog hovers it) → flown
//! again → e-stop lands it in place while commands keep coming → a reset while it is still
//! descending is refused → the reset once landed does not resume the old command → a fresh one is
//! acted on. Another: commands replayed byte for byte never act; a new driver flies it; stopping
//! the operator with the vehicle in the air lands it before `run` returns.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    collections::BTreeMap,
    net::TcpListener,
    sync::{
        atomic::{AtomicBool, Ordering},
        mpsc, Arc, Mutex,
    },
    time::{Duration, Instant},
};

use hitl_op_sim::Sim;
use hitl_schemas::{ControlSource, FlightMode, Pose, VehicleCommand, VehicleState, Velocity};
use hitl_sdk::{
    keys,
    wiring::{InputWiring, OutputWiring, Wiring},
    InputMode, Node, Operator, Rate, RunningFlag,
};
use serde_json::{json, Value};
use zenoh::{Session, Wait};

const WAIT: Duration = Duration::from_secs(10);

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The sim's wiring: `command` from a `driver`, every output under `sim`.
fn wiring(flow: &str, port: u16) -> Wiring {
    let world = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/worlds/goto-tag.yaml"
    );
    let output = |name: &str, r#type: &str| {
        (
            name.to_owned(),
            OutputWiring {
                key: keys::data(flow, "sim", name),
                r#type: Some(r#type.into()),
            },
        )
    };
    Wiring {
        flow: flow.into(),
        operator: "sim".into(),
        inputs: BTreeMap::from([(
            "command".into(),
            InputWiring {
                key: keys::data(flow, "driver", "command"),
                r#type: Some("VehicleCommand".into()),
                mode: InputMode::Latest,
                queue: 1,
            },
        )]),
        outputs: BTreeMap::from([
            output("image", "Image"),
            output("imu", "Imu"),
            output("state", "VehicleState"),
            output("pose", "Pose"),
            output("target", "Pose"),
            output("obstacle", "Pose"),
            output("features", "Features"),
        ]),
        params: json!({
            "world": world,
            "process_noise_m_s": 0.0,
            "command_timeout_s": 0.3,
            "land_timeout_s": 5.0,
            "stop_land_timeout_s": 8.0,
            // A small, slow camera: this test watches ground truth, not frames.
            "camera": { "width": 64, "height": 48, "fx": 50.0, "fy": 50.0, "rate_hz": 5.0 },
        }),
        zenoh: json!({
            "mode": "peer",
            "listen": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
            "scouting": { "multicast": { "enabled": false } },
        }),
    }
}

fn peer(port: u16) -> Session {
    let config = json!({
        "mode": "peer",
        "connect": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
        "scouting": { "multicast": { "enabled": false } },
    });
    zenoh::open(zenoh::Config::from_json5(&config.to_string()).unwrap())
        .wait()
        .unwrap()
}

fn command(mode: FlightMode, vx: f64, vz: f64) -> VehicleCommand {
    VehicleCommand {
        mode,
        velocity: Velocity {
            vx_m_s: vx,
            vz_m_s: vz,
            ..Velocity::default()
        },
        source: ControlSource::Policy,
        ..VehicleCommand::default()
    }
}

/// Publishes its current command (if any) at 50 Hz, like a pilot or the arbiter.
struct Driver {
    /// The command, and how many times it was changed.
    command: Arc<Mutex<(u64, Option<VehicleCommand>)>>,
    /// The change the publishing thread has taken up (nothing older is published after it).
    taken: mpsc::Receiver<u64>,
    done: Arc<AtomicBool>,
}

impl Driver {
    /// An SDK node called `driver`, as the arbiter is one: its commands name their stream and
    /// seq, and it answers for its clock, so the sim acts on them (a raw publisher's would be
    /// refused as stale).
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
            zenoh: json!({
                "mode": "peer",
                "connect": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
                "scouting": { "multicast": { "enabled": false } },
            }),
        };
        let node = Node::from_wiring(wiring).unwrap();
        let command = Arc::new(Mutex::new((0, None::<VehicleCommand>)));
        let done = Arc::new(AtomicBool::new(false));
        let (current, stop) = (Arc::clone(&command), Arc::clone(&done));
        // One change at a time is ever outstanding: `send` waits for each.
        let (taken_tx, taken) = mpsc::sync_channel(16);
        std::thread::Builder::new()
            .name("test-driver".into())
            .spawn(move || {
                let mut output = node.output::<VehicleCommand>("command").unwrap();
                let mut rate = Rate::new(50.0).unwrap();
                let mut last_taken = 0;
                while !stop.load(Ordering::Acquire) {
                    let (change, now) = current.lock().unwrap().clone();
                    if let Some(c) = now {
                        output.send(c).unwrap();
                    }
                    if change != last_taken {
                        last_taken = change;
                        let _ = taken_tx.send(change);
                    }
                    rate.sleep();
                }
            })
            .unwrap();
        Driver {
            command,
            taken,
            done,
        }
    }

    /// Changes the command; returns once the old one is no longer published.
    fn send(&self, command: Option<VehicleCommand>) {
        let change = {
            let mut current = self.command.lock().unwrap();
            *current = (current.0 + 1, command);
            current.0
        };
        while self
            .taken
            .recv_timeout(WAIT)
            .expect("the driver thread stopped")
            < change
        {}
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Release);
    }
}

/// The vehicle as its outputs show it: each state paired with the pose of the same step.
struct Watch {
    states: mpsc::Receiver<VehicleState>,
    poses: mpsc::Receiver<Pose>,
    /// A pose newer than the state it was compared with: it belongs to a later state, so it is
    /// kept for that one. (Consuming it lost every pair after a single dropped pose: each state
    /// then took the next state's pose, and nothing paired again.)
    ahead: std::cell::RefCell<Option<Pose>>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

#[derive(Debug, Clone)]
struct Seen {
    state: VehicleState,
    position: [f64; 3],
}

impl Watch {
    fn start(session: &Session, flow: &str) -> Watch {
        // Minutes of 50 Hz state: never full in practice, and a full one drops the newest (a
        // Zenoh callback must not block), which `next` survives by pairing on stamps.
        let (state_tx, states) = mpsc::sync_channel(8192);
        let (pose_tx, poses) = mpsc::sync_channel(8192);
        let state = session
            .declare_subscriber(keys::data(flow, "sim", "state"))
            .callback(move |s| {
                let _ = state_tx.try_send(hitl_schemas::decode(&s.payload().to_bytes()).unwrap());
            })
            .wait()
            .unwrap();
        let pose = session
            .declare_subscriber(keys::data(flow, "sim", "pose"))
            .callback(move |s| {
                let _ = pose_tx.try_send(hitl_schemas::decode(&s.payload().to_bytes()).unwrap());
            })
            .wait()
            .unwrap();
        Watch {
            states,
            poses,
            ahead: std::cell::RefCell::new(None),
            _subscribers: vec![state, pose],
        }
    }

    /// The next state with its pose (published right after it, with the same stamp).
    fn next(&self, deadline: Instant) -> Option<Seen> {
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let state = self.states.recv_timeout(left).ok()?;
            loop {
                let pose = match self.ahead.borrow_mut().take() {
                    Some(pose) => pose,
                    None => {
                        let left = deadline.saturating_duration_since(Instant::now());
                        self.poses.recv_timeout(left).ok()?
                    }
                };
                if pose.header.stamp_ns == state.header.stamp_ns {
                    return Some(Seen {
                        state,
                        position: pose.position_m,
                    });
                }
                if pose.header.stamp_ns > state.header.stamp_ns {
                    // That state's pose was missed (a stream drops on a full link): keep this
                    // pose for its own state and take the next state.
                    *self.ahead.borrow_mut() = Some(pose);
                    break;
                }
            }
        }
    }

    /// Waits for a state satisfying `want`, checking `always` on every one on the way.
    fn until(
        &self,
        what: &str,
        timeout: Duration,
        always: &dyn Fn(&Seen) -> Result<(), String>,
        want: &dyn Fn(&Seen) -> bool,
    ) -> Seen {
        let deadline = Instant::now() + timeout;
        let mut last = None;
        loop {
            let Some(seen) = self.next(deadline) else {
                panic!("never {what} within {timeout:?}; last seen {last:?}");
            };
            if let Err(broken) = always(&seen) {
                panic!("while waiting for {what}: {broken}; seen {seen:?}");
            }
            if want(&seen) {
                return seen;
            }
            last = Some(seen);
        }
    }
}

fn anything(_: &Seen) -> Result<(), String> {
    Ok(())
}

fn estop(session: &Session, flow: &str, reset: bool) -> Value {
    let verb = if reset {
        keys::ESTOP_RESET
    } else {
        keys::ESTOP
    };
    let replies = session
        .get(keys::control(flow, "*", verb))
        .timeout(WAIT)
        .wait()
        .unwrap();
    let reply = replies.recv().expect("no answer to the e-stop");
    let bytes = reply.result().unwrap().payload().to_bytes().into_owned();
    serde_json::from_slice(&bytes).unwrap()
}

fn horizontal_distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The sim of `flow` running in a thread on `port`: its running flag, and what `run` returned.
fn start_sim(flow: &str, port: u16) -> (RunningFlag, mpsc::Receiver<Result<(), String>>) {
    let node = Node::from_wiring(wiring(flow, port)).unwrap();
    let params = node.params::<hitl_op_sim::Params>().unwrap();
    let config = Sim::configure(params, std::path::Path::new(".")).unwrap();
    let running = node.running_flag();
    let (ended_tx, ended) = mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("sim-under-test".into())
        .spawn(move || {
            let _ = ended_tx.send(Sim::run(node, config).map_err(|e| e.to_string()));
        })
        .unwrap();
    (running, ended)
}

#[test]
fn nan_is_refused_estop_lands_in_place_and_reset_waits_for_the_ground_and_a_fresh_command() {
    hitl_sdk::init_logging();
    let flow = format!("sim-estop-{}", std::process::id());
    let port = free_port();
    let (running, ended) = start_sim(&flow, port);

    let session = peer(port);
    let watch = Watch::start(&session, &flow);
    let driver = Driver::start(&flow, port);

    // Flown by commands.
    driver.send(Some(command(FlightMode::Velocity, 0.5, 0.0)));
    watch.until("flown by the driver", WAIT, &anything, &|s| {
        s.state.mode == FlightMode::Velocity && s.state.velocity_body_m_s[0] > 0.2
    });

    // NaN commands are refused: as if none came, so the watchdog hovers the vehicle.
    driver.send(Some(command(FlightMode::Velocity, f64::NAN, 0.5)));
    let hovering = watch.until(
        "hovering on the watchdog",
        Duration::from_secs(2),
        &anything,
        &|s| s.state.mode == FlightMode::Hover && s.state.watchdog_active,
    );
    assert!(
        hovering.position.iter().all(|c| c.is_finite()) && hovering.state.altitude_m > 0.3,
        "{hovering:?}"
    );

    driver.send(Some(command(FlightMode::Velocity, 0.5, 0.0)));
    watch.until("flown again", WAIT, &anything, &|s| {
        s.state.mode == FlightMode::Velocity && s.state.velocity_body_m_s[0] > 0.2
    });

    // E-stop while the driver keeps commanding: it lands where it is.
    let reply = estop(&session, &flow, false);
    assert_eq!(reply["ok"], true, "{reply}");
    assert_eq!(reply["operator"], "sim", "{reply}");
    assert_eq!(reply["state"], "e_stop", "{reply}");
    let stopped = watch.until(
        "landing on the e-stop",
        Duration::from_secs(2),
        &anything,
        &|s| {
            s.state.mode == FlightMode::Landing
                && s.state.last_command_source == ControlSource::Estop
        },
    );
    let in_place = |s: &Seen| {
        let moved = horizontal_distance(s.position, stopped.position);
        if moved < 0.02 && s.state.velocity_body_m_s[0].abs() < 1e-9 {
            Ok(())
        } else {
            Err(format!("moved {moved:.3} m from where the e-stop found it"))
        }
    };
    // A reset half-way down is refused: the vehicle keeps landing in place.
    watch.until("half-way down", Duration::from_secs(4), &in_place, &|s| {
        s.state.altitude_m < stopped.state.altitude_m - 0.3
    });
    driver.send(None);
    let reply = estop(&session, &flow, true);
    assert_eq!(reply["ok"], false, "{reply}");
    assert_eq!(reply["state"], "e_stop", "{reply}");
    // Landed, with the old command no longer coming: the reset is obeyed.
    watch.until("landed on the e-stop", WAIT, &in_place, &|s| {
        s.state.mode == FlightMode::Landed
    });
    let reply = estop(&session, &flow, true);
    let reset_ns = hitl_sdk::now_ns();
    assert_eq!(reply["ok"], true, "{reply}");
    assert_eq!(reply["state"], "normal", "{reply}");
    let still_landed = |s: &Seen| {
        in_place(s)?;
        match s.state.mode {
            FlightMode::Landed => Ok(()),
            other => Err(format!("the stale command was resumed: {other:?}")),
        }
    };
    // Ten states (0.2 s, 40 physics steps) after the reset: still landed where it was.
    let mut after_reset = 0;
    while after_reset < 10 {
        let seen = watch
            .next(Instant::now() + WAIT)
            .expect("no state after the reset");
        still_landed(&seen).unwrap_or_else(|broken| panic!("after the reset: {broken}"));
        after_reset += u32::from(seen.state.header.stamp_ns > reset_ns);
    }

    // A fresh command after the reset is acted on (the sim takes off only at an episode's
    // reset, so from the floor it stays where it is, commanded: no e-stop in the way).
    driver.send(Some(command(FlightMode::Hover, 0.0, 0.0)));
    let obeyed = watch.until("a fresh command acted on", WAIT, &anything, &|s| {
        s.state.command_handled_ns > reset_ns
    });
    assert_eq!(obeyed.state.last_command_source, ControlSource::Policy);

    drop(driver);
    running.stop();
    let result = ended.recv_timeout(WAIT).expect("the sim did not return");
    assert_eq!(result, Ok(()));
}

/// Commands captured in flight and sent again, byte for byte, once the driver is gone: none is
/// acted on (each came already), so the watchdog that took over keeps the vehicle; a new
/// driver's fresh commands are obeyed at once, and stopping the operator in the air lands it
/// before `run` returns.
#[test]
fn replayed_commands_neither_move_the_vehicle_nor_feed_its_watchdog() {
    hitl_sdk::init_logging();
    let flow = format!("sim-replay-{}", std::process::id());
    let port = free_port();
    let (running, ended) = start_sim(&flow, port);
    let session = peer(port);
    let watch = Watch::start(&session, &flow);
    let captured = Arc::new(Mutex::new(Vec::<Vec<u8>>::new()));
    let _capture = session
        .declare_subscriber(keys::data(&flow, "driver", "command"))
        .callback({
            let captured = Arc::clone(&captured);
            move |sample| {
                captured
                    .lock()
                    .unwrap()
                    .push(sample.payload().to_bytes().into_owned())
            }
        })
        .wait()
        .unwrap();

    let driver = Driver::start(&flow, port);
    driver.send(Some(command(FlightMode::Velocity, 0.5, 0.0)));
    watch.until("flown by the driver", WAIT, &anything, &|s| {
        s.state.mode == FlightMode::Velocity && s.state.velocity_body_m_s[0] > 0.2
    });
    // Enough of the driver's commands to replay: on a loaded machine the vehicle can be at speed
    // after fewer than ten.
    let deadline = Instant::now() + WAIT;
    while captured.lock().unwrap().len() < 10 {
        assert!(
            Instant::now() < deadline,
            "the driver's commands were not seen"
        );
        std::thread::sleep(Duration::from_millis(20)); // polling a count, not timing the flow
    }
    drop(driver);
    let held = watch.until("held by the watchdog", WAIT, &anything, &|s| {
        s.state.watchdog_active && s.state.mode == FlightMode::Hover
    });
    let replay: Vec<Vec<u8>> = captured.lock().unwrap().clone();
    assert!(
        replay.len() >= 10,
        "only {} commands captured",
        replay.len()
    );

    // The capture again, at the driver's 50 Hz, from a publisher of its own.
    let replayed = Arc::new(AtomicBool::new(false));
    let replayer = std::thread::Builder::new()
        .name("replayer".into())
        .spawn({
            let publisher = session
                .declare_publisher(keys::data(&flow, "driver", "command"))
                .wait()
                .unwrap();
            let replayed = Arc::clone(&replayed);
            move || {
                let mut rate = Rate::new(50.0).unwrap();
                for payload in replay {
                    publisher.put(payload).wait().unwrap();
                    rate.sleep();
                }
                replayed.store(true, Ordering::Release);
            }
        })
        .unwrap();
    let untouched = |s: &Seen| {
        if s.state.command_handled_ns != held.state.command_handled_ns {
            return Err("a replayed command was acted on".to_owned());
        }
        if !s.state.watchdog_active || s.state.mode == FlightMode::Velocity {
            return Err("the replay fed the watchdog: it flies a command again".to_owned());
        }
        Ok(())
    };
    watch.until(
        "the replay's end",
        Duration::from_secs(30),
        &untouched,
        &|_| replayed.load(Ordering::Acquire),
    );
    replayer.join().unwrap();

    // A new run of the driver is a new stream: acted on at once.
    let driver = Driver::start(&flow, port);
    driver.send(Some(command(FlightMode::Velocity, 0.0, 0.5)));
    watch.until("flown by the new driver", WAIT, &anything, &|s| {
        s.state.mode == FlightMode::Velocity && s.state.velocity_body_m_s[2] > 0.2
    });

    // Stopping the operator in the air: it lands before `run` returns.
    drop(driver);
    running.stop();
    let down = watch.until("landed on stop", WAIT, &anything, &|s| {
        s.state.mode == FlightMode::Landed
    });
    assert!(down.state.altitude_m.abs() < 1e-9, "{down:?}");
    let result = ended
        .recv_timeout(WAIT)
        .expect("the sim did not return after landing");
    assert_eq!(result, Ok(()));
}

/// The cause of a CI failure ("never flown by the driver within 10s; last seen None" while the
/// sim flew): one pose dropped on a full link made every later state miss its pose.
#[test]
fn a_dropped_pose_loses_only_its_own_state() {
    let (state_tx, states) = mpsc::sync_channel(16);
    let (pose_tx, poses) = mpsc::sync_channel(16);
    for stamp_ns in 1..=5 {
        let mut state = VehicleState::default();
        state.header.stamp_ns = stamp_ns;
        state_tx.send(state).unwrap();
        if stamp_ns != 2 {
            let mut pose = Pose::default();
            pose.header.stamp_ns = stamp_ns;
            pose_tx.send(pose).unwrap();
        }
    }
    let watch = Watch {
        states,
        poses,
        ahead: std::cell::RefCell::new(None),
        _subscribers: Vec::new(),
    };
    let deadline = Instant::now() + Duration::from_millis(100);
    let paired: Vec<u64> = std::iter::from_fn(|| watch.next(deadline))
        .map(|seen| seen.state.header.stamp_ns)
        .collect();
    assert_eq!(paired, [1, 3, 4, 5]);
}
