//! A hostile peer on the network: while the embedded default flies, another Zenoh session sends
//! well-typed but absurd messages — 0×0 and lying images, NaN and infinities in every float,
//! empty and million-element vectors, stamps and sequence numbers at `u64::MAX` — and plain
//! garbage on every data key of the flow. No operator may crash or restart, the episodes still
//! fly, and the operators say what they dropped.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    collections::BTreeMap,
    sync::{
        atomic::{AtomicBool, Ordering},
        Arc, Mutex,
    },
    time::Duration,
};

use hitl_flow_e2e::{
    events::{FlowEvent, UpEvents},
    *,
};
use hitl_schemas::*;
use zenoh::Wait;

const EPISODES: u64 = 3;

/// Encoded messages.
type Messages = Vec<Vec<u8>>;

fn absurd_header() -> Header {
    Header {
        seq: u64::MAX,
        stamp_ns: u64::MAX,
        ..Default::default()
    }
}

/// Absurd messages of type `name`, encoded; each would do harm if an operator believed it.
/// `huge` adds the million-element ones (sent rarely: they are megabytes each).
fn absurd(name: &str, huge: bool) -> Vec<Vec<u8>> {
    let header = absurd_header();
    let nan_velocity = Velocity {
        vx_m_s: f64::NAN,
        vy_m_s: f64::INFINITY,
        vz_m_s: f64::NEG_INFINITY,
        yaw_rate_rad_s: 1e300,
    };
    let mut out: Vec<Vec<u8>> = Vec::new();
    let mut add = |bytes: Result<Vec<u8>, EncodeError>| out.push(bytes.unwrap());
    match name {
        "Image" => {
            for (width, height, encoding, len) in [
                (0, 0, ImageEncoding::Rgb8, 0),
                (0, 0, ImageEncoding::Mono8, 0),
                (1, 1, ImageEncoding::Mono8, 1),
                (2, 1, ImageEncoding::Rgb8, 6),
                (640, 480, ImageEncoding::Mono8, 10),
                (u32::MAX, u32::MAX, ImageEncoding::Rgb8, 3),
                (1, 640, ImageEncoding::Mono8, 640),
                (640, 1, ImageEncoding::Rgb8, 1920),
                (16, 16, ImageEncoding::Jpeg, 256),
            ] {
                add(encode(&Image {
                    header,
                    width,
                    height,
                    encoding,
                    data: vec![0x5a; len].into(),
                    chain: Chain::default(),
                }));
            }
            add(encode(&Image {
                header,
                width: 2,
                height: 1,
                data: vec![0; 2].into(),
                chain: absurd_chain(),
                ..Image::default()
            }));
        }
        "Features" => {
            for values in [
                vec![f32::NAN; 4],
                vec![f32::INFINITY; 4],
                vec![],
                vec![0.0; 3],
            ] {
                add(encode(&Features {
                    header,
                    source_seq: u64::MAX,
                    names: vec!["x".into(); values.len()],
                    values,
                    valid: true,
                    chain: Chain::default(),
                }));
            }
            add(encode(&Features {
                header,
                values: vec![0.0; 9],
                valid: true,
                chain: absurd_chain(),
                ..Features::default()
            }));
            if huge {
                add(encode(&Features {
                    header,
                    values: vec![0.25; 1_000_000],
                    valid: true,
                    ..Features::default()
                }));
            }
        }
        "PolicyAction" => {
            for action in [
                vec![f32::NAN; 4],
                vec![f32::NEG_INFINITY; 4],
                vec![],
                vec![0.1; 3],
            ] {
                add(encode(&PolicyAction {
                    header,
                    action,
                    input_seq: u64::MAX,
                    uncertainty: Some(f32::NAN),
                    ..PolicyAction::default()
                }));
            }
            if huge {
                add(encode(&PolicyAction {
                    header,
                    action: vec![0.25; 1_000_000],
                    ..PolicyAction::default()
                }));
            }
        }
        "HumanInput" => {
            for axes in [
                vec![f32::NAN; 4],
                vec![f32::INFINITY, 0.0, 0.0, 0.0],
                vec![],
            ] {
                add(encode(&HumanInput {
                    header,
                    axes,
                    buttons: vec![true, true],
                    deadman: false,
                    estop: false,
                    chain: Chain::default(),
                }));
            }
            add(encode(&HumanInput {
                header,
                axes: vec![0.0; 4],
                chain: absurd_chain(),
                ..HumanInput::default()
            }));
            if huge {
                add(encode(&HumanInput {
                    header,
                    axes: vec![0.0; 1_000_000],
                    buttons: vec![true; 1_000_000],
                    ..HumanInput::default()
                }));
            }
        }
        "VehicleCommand" => {
            add(encode(&VehicleCommand {
                header,
                mode: FlightMode::Velocity,
                velocity: nan_velocity,
                source: ControlSource::Policy,
                chain: Chain::default(),
            }));
            add(encode(&VehicleCommand {
                header,
                mode: FlightMode::Velocity,
                source: ControlSource::Policy,
                chain: absurd_chain(),
                ..VehicleCommand::default()
            }));
        }
        "VehicleState" => {
            add(encode(&VehicleState {
                header,
                mode: FlightMode::Velocity,
                velocity_body_m_s: [f64::NAN, f64::INFINITY, 1e300],
                altitude_m: f64::NAN,
                battery_fraction: f32::NAN,
                last_command_source: ControlSource::Policy,
                watchdog_active: false,
                episode_id: u64::MAX,
                collided: false,
                command_stamp_ns: u64::MAX,
                command_handled_ns: u64::MAX,
            }));
        }
        "Pose" => {
            add(encode(&Pose {
                header,
                position_m: [f64::NAN, f64::INFINITY, -1e300],
                orientation: [f64::NAN, 0.0, 0.0, 0.0],
            }));
            add(encode(&Pose {
                header,
                position_m: [0.0; 3],
                orientation: [0.0; 4], // not a rotation
            }));
        }
        "TagDetections" => {
            let detection = TagDetection {
                id: u32::MAX,
                family: "tag36h11".into(),
                corners_px: [[f64::NAN; 2]; 4],
                center_px: [f64::INFINITY; 2],
                decision_margin: f32::NAN,
            };
            add(encode(&TagDetections {
                header,
                image_seq: u64::MAX,
                image_width: 0,
                image_height: 0,
                detections: vec![detection.clone()],
            }));
            if huge {
                add(encode(&TagDetections {
                    header,
                    detections: vec![detection; 10_000],
                    ..TagDetections::default()
                }));
            }
        }
        "TaskStatus" => {
            add(encode(&TaskStatus {
                header,
                episode_id: u64::MAX,
                outcome: TaskOutcome::Running,
                elapsed_s: f64::NAN,
                detail: String::new(),
            }));
        }
        "Imu" => {
            add(encode(&Imu {
                header,
                accel_m_s2: [f64::NAN; 3],
                gyro_rad_s: [f64::INFINITY; 3],
            }));
        }
        "ControlTick" => {
            add(encode(&ControlTick {
                header,
                tick_id: u64::MAX,
                human_command: nan_velocity,
                policy_command: Some(nan_velocity),
                executed_command: nan_velocity,
                ..ControlTick::default()
            }));
        }
        // Types without floats (Tick, EpisodeEvent, PolicyInfo): a believable one could only be
        // refused by knowing who may send it, which is the flow's access control, not input
        // checking; they get the garbage below.
        _ => {}
    }
    // Garbage every receiver must count and drop: not CBOR, a truncated map, the wrong type.
    out.push(vec![0xff, 0x00, 0x13]);
    out.push(vec![0xbf, 0x66, b'h', b'e', b'a', b'd']);
    out.push(encode(&Tick::default()).unwrap());
    out
}

#[test]
fn a_hostile_peer_flooding_every_key_does_not_take_the_flight_down() {
    let mut up = UpEvents::fly_the_default(EPISODES, 240);
    up.ready("arbiter", Duration::from_secs(60));
    let peer = client(up.port);

    // Every data key the flow publishes on, with its type (the encoding's schema), as seen.
    let keys: Arc<Mutex<BTreeMap<String, String>>> = Arc::default();
    let _discovery = peer
        .declare_subscriber("hitl/sim-goto-tag/*/*")
        .callback({
            let keys = Arc::clone(&keys);
            move |sample| {
                let key = sample.key_expr().as_str();
                if key.contains("/@") {
                    return;
                }
                // "application/cbor;Features": the type is the encoding's schema.
                let encoding = sample.encoding().to_string();
                let Some((_, name)) = encoding.split_once(';') else {
                    return;
                };
                let name = name.to_owned();
                let mut keys = keys.lock().unwrap();
                if !keys.contains_key(key) {
                    keys.insert(key.to_owned(), name);
                }
            }
        })
        .wait()
        .unwrap();

    // The flood: every 20 ms one absurd message on every key seen so far, the megabyte ones
    // every 2 s, until the flow ends.
    let done = Arc::new(AtomicBool::new(false));
    let flooder = std::thread::Builder::new()
        .name("hostile".into())
        .spawn({
            let (keys, done, peer) = (Arc::clone(&keys), Arc::clone(&done), peer.clone());
            move || {
                let mut cycle = 0usize;
                let mut sent = 0u64;
                let mut types = std::collections::BTreeSet::new();
                // Encoded once per type: (the usual ones, with the megabyte ones too).
                let mut encoded: BTreeMap<String, (Messages, Messages)> = BTreeMap::new();
                while !done.load(Ordering::Relaxed) {
                    let known = keys.lock().unwrap().clone();
                    for (index, (key, name)) in known.iter().enumerate() {
                        let (usual, with_huge) = encoded
                            .entry(name.clone())
                            .or_insert_with(|| (absurd(name, false), absurd(name, true)));
                        let variants = if cycle.is_multiple_of(100) {
                            with_huge
                        } else {
                            usual
                        };
                        let bytes = &variants[(cycle + index) % variants.len()];
                        if peer.put(key.as_str(), bytes.clone()).wait().is_ok() {
                            sent += 1;
                            types.insert(name.clone());
                        }
                    }
                    cycle += 1;
                    std::thread::sleep(Duration::from_millis(20));
                }
                (sent, types)
            }
        })
        .unwrap();

    let status = up.wait_exit(Duration::from_secs(300));
    done.store(true, Ordering::Relaxed);
    let (sent, types) = flooder.join().unwrap();
    let output = up.output();
    eprintln!("hostile peer sent {sent} messages of types {types:?}");
    assert!(status.success(), "{output}");

    // It attacked what matters: images, features, actions, the human, the vehicle's command.
    for name in [
        "Image",
        "Features",
        "PolicyAction",
        "HumanInput",
        "VehicleCommand",
    ] {
        assert!(types.contains(name), "never attacked {name}: {types:?}");
    }
    // The safety core never had to step in while the episodes flew (it does once the flow
    // stops and its peers go): not in the arbiter's lines, not in its ticks.
    let flying = output.split("stopping the flow").next().unwrap_or_default();
    for line in flying.lines() {
        assert!(
            !line.contains("→ failsafe"),
            "the attack disturbed the flight: {line}\n{output}"
        );
    }
    let safety = while_flying(&up.seen)
        .iter()
        .find(|e| matches!(e, FlowEvent::SafetyState { .. }));
    assert!(
        safety.is_none(),
        "the attack disturbed the flight: {safety:?}"
    );
    // Nobody crashed or came back.
    for line in output.lines() {
        assert!(
            !(line.contains("restarting in") || line.contains("failed:")),
            "an operator went down: {line}\n{output}"
        );
    }
    let exited = while_flying(&up.seen)
        .iter()
        .find(|e| matches!(e, FlowEvent::OperatorExited { .. }));
    assert!(exited.is_none(), "an operator went down: {exited:?}");
    let restarted = up.seen.iter().find(|e| {
        matches!(
            e,
            FlowEvent::OperatorExited {
                restarting: true,
                ..
            }
        )
    });
    assert!(restarted.is_none(), "an operator came back: {restarted:?}");
    // The episodes flew (the shipped policy reaches the tag in ≥ 90 % without an attacker).
    let (summary, total, successes) = episode_summary(&output);
    assert_eq!(total, EPISODES, "{summary}");
    assert!(successes + 1 >= EPISODES, "{summary}\n{output}");
    // And each receiver said what it dropped, rather than acting on it or staying silent.
    for operator in ["apriltag", "policy", "arbiter", "sim", "task", "expert"] {
        assert!(
            output
                .lines()
                .any(|l| l.trim_start().starts_with(operator) && l.contains("dropped a message")),
            "'{operator}' reported nothing dropped:\n{output}"
        );
    }
}

/// A peer that subscribes to the whole flow and then stops reading (its callback never
/// returns, so Zenoh stops draining its links): a paused `topic echo`, a hung tool, any peer
/// at all. Its links' queues fill, and no operator may wait for it — the sim's physics and the
/// arbiter's ticks go on, every episode flies to a verdict without a failsafe, and Zenoh never
/// has to close a link it could not push on. (With the publishers blocking, the sim's state
/// stopped for the 5 s Zenoh waits before closing the link, and the arbiter failed safe.)
#[test]
fn a_peer_that_stops_reading_does_not_stall_the_flight() {
    let mut up = UpEvents::fly_the_default(EPISODES, 240);
    up.ready("arbiter", Duration::from_secs(60));
    // A peer as the operators are (linked to each directly), not a client behind the router.
    let config = zenoh::Config::from_json5(&format!(
        r#"{{ mode: "peer", connect: {{ endpoints: ["tcp/127.0.0.1:{}"] }}, listen: {{ endpoints: ["tcp/127.0.0.1:0"] }}, scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: true }} }} }}"#,
        up.port
    ))
    .unwrap();
    let peer = zenoh::open(config).wait().unwrap();
    let (stuck_tx, stuck) = std::sync::mpsc::sync_channel::<()>(1);
    let (release, released) = std::sync::mpsc::sync_channel::<()>(1);
    let released = Mutex::new(released);
    let _stuck = peer
        .declare_subscriber("hitl/sim-goto-tag/**")
        .callback(move |_| {
            let _ = stuck_tx.try_send(());
            // Holds this Zenoh thread until the test ends; later samples queue behind it.
            let _ = released.lock().unwrap().recv();
        })
        .wait()
        .unwrap();
    stuck.recv_timeout(Duration::from_secs(60)).unwrap();

    let status = up.wait_exit(Duration::from_secs(300));
    drop(release);
    // The stuck peer is this test's own Zenoh session, not the product's. Held for minutes while
    // the flow's peers came and went, its routing has been seen to panic in a Zenoh thread
    // ("Unknown initial interest", zenoh 1.10.2 hat/peer/interests.rs) and to poison a lock that
    // closing the session then unwraps. Closed here so such a panic stays the attacker's: what
    // this test asserts is the flight's, below.
    let closed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || {
        drop(_stuck);
        drop(peer);
    }));
    if closed.is_err() {
        eprintln!("the stuck peer's own Zenoh session panicked while closing (see above)");
    }
    let output = up.output();
    assert!(status.success(), "{output}");
    let flight = output.split("stopping the flow").next().unwrap_or_default();
    assert!(
        !flight.contains("→ failsafe"),
        "a failsafe while a peer was stuck:\n{output}"
    );
    let safety = while_flying(&up.seen)
        .iter()
        .find(|e| matches!(e, FlowEvent::SafetyState { .. }));
    assert!(
        safety.is_none(),
        "a failsafe while a peer was stuck: {safety:?}"
    );
    assert!(
        !output.contains("Closing transport"),
        "an operator blocked on the stuck peer until Zenoh closed its link:\n{output}"
    );
    let ended = up
        .seen
        .iter()
        .filter(|e| matches!(e, FlowEvent::EpisodeEnded { .. }))
        .count();
    assert!(
        ended as u64 >= EPISODES,
        "not every episode ended: {ended} of {EPISODES}\n{output}"
    );
}

/// The events before `up` began to stop the flow.
fn while_flying(seen: &[FlowEvent]) -> &[FlowEvent] {
    let stopping = seen
        .iter()
        .position(|e| matches!(e, FlowEvent::FlowStopping { .. }))
        .unwrap_or(seen.len());
    &seen[..stopping]
}

/// A provenance chain no SDK would send: 300 hops of stamps at the ends of the range, the first
/// with a 10 kB name. Receivers refuse it on decoding (at most 16 hops of 64-byte names), at the
/// cost of reading its length; a message carrying it is counted as undecodable. (Small enough
/// that a command or human input carrying it, ~35 kB, is within its type's size limit: the test
/// is the chain's own bound, not the size limit.)
fn absurd_chain() -> Chain {
    Chain {
        origin_ns: u64::MAX,
        hops: (0..300u64)
            .map(|i| Hop {
                operator: if i == 0 {
                    "é".repeat(5_000)
                } else {
                    "x".repeat(8)
                },
                seq: u64::MAX - i,
                received_ns: u64::MAX,
                sent_ns: i,
            })
            .collect(),
    }
}
