//! Every message type of the registry between Rust and a Python operator (python/hitl_flow,
//! cbor2), both ways, over real Zenoh: the values a Python user writes as dicts reach Rust as
//! the very structs below, and the reverse, compared field by field. Each also travels
//! "hostile" — 0.5 made NaN, 1.5 +inf, -1.5 -inf, re-encoded as doubles — as any peer could
//! send it. The Python half is tests/python/interop_check.py, which holds the same values.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    collections::BTreeMap,
    process::{Command, Stdio},
    sync::mpsc,
    time::{Duration, Instant},
};

use cbor4ii::core::{dec::Decode, enc::Encode, utils, Value};
use hitl_flow_e2e::*;
use hitl_schemas::*;
use serde_json::json;
use zenoh::Wait;

const FLOW: &str = "interop";
const U64_MAX: u64 = u64::MAX;

/// One type's two versions as Rust encodes them, and how to read a message of that type back
/// as comparable text (the header, which each sender sets itself, left out).
struct Case {
    name: &'static str,
    plain: Vec<u8>,
    hostile: Vec<u8>,
    describe: fn(&[u8]) -> Result<String, DecodeError>,
}

fn describe<M: Message + std::fmt::Debug>(bytes: &[u8]) -> Result<String, DecodeError> {
    let mut message: M = decode(bytes)?;
    let seq = message.header().seq;
    *message.header_mut() = Header::default();
    // What the Python SDK's output adds to a chained message it sends: its own hop, last, with
    // the seq it sent and its send time. Checked here, then taken off to compare the rest.
    if let Some(chain) = message.chain_mut() {
        let added = chain
            .hops
            .last()
            .is_some_and(|hop| hop.operator == "py" && hop.seq == seq && hop.sent_ns > 0);
        if added {
            chain.hops.pop();
        }
    }
    Ok(format!("{message:?}"))
}

fn case<M: Message + std::fmt::Debug>(message: M) -> Case {
    let plain = encode(&message).unwrap();
    let hostile = hostile(&plain);
    Case {
        name: M::TYPE_NAME,
        plain,
        hostile,
        describe: describe::<M>,
    }
}

/// The same message with every 0.5 → NaN, 1.5 → +inf, -1.5 → -inf, every float re-encoded
/// as a double (as cbor2 writes them) — the Python side applies the same rule.
fn hostile(bytes: &[u8]) -> Vec<u8> {
    fn swap(value: Value) -> Value {
        match value {
            Value::Float(0.5) => Value::Float(f64::NAN),
            Value::Float(1.5) => Value::Float(f64::INFINITY),
            Value::Float(-1.5) => Value::Float(f64::NEG_INFINITY),
            Value::Array(items) => Value::Array(items.into_iter().map(swap).collect()),
            Value::Map(entries) => {
                Value::Map(entries.into_iter().map(|(k, v)| (k, swap(v))).collect())
            }
            other => other,
        }
    }
    let value = Value::decode(&mut utils::SliceReader::new(bytes)).unwrap();
    let mut writer = utils::BufWriter::new(Vec::new());
    swap(value).encode(&mut writer).unwrap();
    writer.into_inner()
}

fn velocity(vx_m_s: f64, vy_m_s: f64, vz_m_s: f64, yaw_rate_rad_s: f64) -> Velocity {
    Velocity {
        vx_m_s,
        vy_m_s,
        vz_m_s,
        yaw_rate_rad_s,
    }
}

fn chain() -> Chain {
    Chain {
        origin_ns: 1,
        hops: vec![
            Hop {
                operator: "sim".into(),
                seq: U64_MAX,
                received_ns: 0,
                sent_ns: 2,
            },
            Hop {
                operator: "apriltag".into(),
                seq: 3,
                received_ns: 3,
                sent_ns: U64_MAX,
            },
        ],
    }
}

/// The values of interop_check.py's MESSAGES, as Rust structs.
fn cases() -> Vec<Case> {
    vec![
        case(Tick {
            header: Header::default(),
            count: U64_MAX,
            payload: vec![0, 1, 0xff].into(),
        }),
        case(Image {
            header: Header::default(),
            width: 2,
            height: 1,
            encoding: ImageEncoding::Rgb8,
            data: (0..6).collect::<Vec<u8>>().into(),
            chain: chain(),
        }),
        case(Imu {
            header: Header::default(),
            accel_m_s2: [0.5, -1.5, 9.75],
            gyro_rad_s: [1.5, 0.125, -0.25],
        }),
        case(Pose {
            header: Header::default(),
            position_m: [0.5, 1.5, -1.5],
            orientation: [1.0, 0.0, -0.0, 0.25],
        }),
        case(Gaze {
            header: Header::default(),
            x: 0.5,
            y: 1.5,
            valid: true,
            confidence: -1.5,
        }),
        case(FilteredGaze {
            header: Header::default(),
            x: 0.5,
            y: 1.5,
            valid: true,
            label: GazeLabel::Fixation,
            fixation: U64_MAX,
            velocity_deg_s: 1.5,
        }),
        case(VehicleState {
            header: Header::default(),
            mode: FlightMode::Velocity,
            velocity_body_m_s: [0.5, -1.5, 0.0],
            altitude_m: 1.5,
            battery_fraction: 0.5,
            last_command_source: ControlSource::Policy,
            watchdog_active: false,
            episode_id: U64_MAX,
            collided: true,
            command_stamp_ns: 41,
            command_handled_ns: U64_MAX,
        }),
        case(VehicleCommand {
            header: Header::default(),
            mode: FlightMode::Velocity,
            velocity: velocity(0.5, 1.5, -1.5, 0.25),
            source: ControlSource::Human,
            chain: chain(),
        }),
        case(TagDetections {
            header: Header::default(),
            image_seq: U64_MAX,
            image_width: 640,
            image_height: 480,
            detections: vec![TagDetection {
                id: 3,
                family: "tag36h11".into(),
                corners_px: [[0.5, 1.5], [-1.5, 4.0], [5.0, 6.0], [7.0, 8.0]],
                center_px: [4.0, 1.5],
                decision_margin: 0.5,
            }],
        }),
        case(Features {
            header: Header::default(),
            source_seq: 41,
            values: vec![0.5, 1.5, -1.5, 0.0, f32::from_bits(0x200), 2f32.powi(127)], // 2^-140, subnormal
            names: ["a", "b", "c", "d", "subnormal", "huge"]
                .map(String::from)
                .into(),
            valid: true,
            chain: chain(),
        }),
        case(PolicyAction {
            header: Header::default(),
            action: vec![0.5, -1.5, 1.5, 0.25],
            model_id: "0123456789ab".into(),
            input_seq: U64_MAX,
            inference_us: u32::MAX,
            uncertainty: Some(0.5),
            chain: chain(),
        }),
        case(PolicyInfo {
            header: Header::default(),
            model_id: "0123456789ab".into(),
            model_name: "model.onnx".into(),
            input_names: vec!["features".into()],
            output_names: vec!["action".into()],
            loaded_at_ns: U64_MAX,
            shadow_model_id: None,
        }),
        case(ModelFile {
            header: Header::default(),
            model_id: "0123456789ab".into(),
            model_name: "model.onnx".into(),
            source: "models/model.onnx".into(),
            onnx: vec![8u8, 1, 0, 0xff].into(),
        }),
        case(HumanInput {
            header: Header::default(),
            axes: vec![0.5, 1.5, -1.5, 0.0],
            buttons: vec![true, false],
            deadman: true,
            estop: false,
            chain: chain(),
        }),
        case(TaskStatus {
            header: Header::default(),
            episode_id: 9,
            outcome: TaskOutcome::TargetLost,
            elapsed_s: 1.5,
            detail: "lost the tag".into(),
        }),
        case(EpisodeEvent {
            header: Header::default(),
            episode_id: U64_MAX,
            kind: EpisodeEventKind::InterventionStarted,
            outcome: TaskOutcome::Running,
            episode_kind: EpisodeKind::Rollout,
            cause: InterventionCause::StickOverride,
        }),
        case(ControlTick {
            header: Header::default(),
            tick_id: U64_MAX,
            state: "Autonomous".into(),
            episode_id: 3,
            source: ControlSource::Policy,
            deadman: true,
            human_command: velocity(0.5, 0.0, 0.0, 0.0),
            policy_command: Some(velocity(1.5, -1.5, 0.25, 0.5)),
            executed_command: velocity(1.5, -1.5, 0.25, 0.5),
            intervention: false,
            intervention_cause: InterventionCause::None,
            episode_kind: Some(EpisodeKind::Rollout),
            human_stamp_ns: U64_MAX,
            human_received_ns: 0,
            command_seq: U64_MAX,
            command_chain: chain(),
        }),
    ]
}

#[test]
fn the_cases_cover_every_registered_type_once() {
    let mut covered: Vec<&str> = cases().iter().map(|c| c.name).collect();
    covered.sort_unstable();
    let mut registered = registry::names();
    registered.sort_unstable();
    assert_eq!(
        covered, registered,
        "add the new type here and in interop_check.py"
    );
}

#[test]
fn every_type_travels_between_python_and_rust_both_ways_with_nan_and_infinities() {
    let cases = cases();
    let port = free_port();
    let session = zenoh::open(
        zenoh::Config::from_json5(
            &json!({
                "mode": "peer",
                "listen": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
                "scouting": { "multicast": { "enabled": false } },
            })
            .to_string(),
        )
        .unwrap(),
    )
    .wait()
    .unwrap();

    // What the Python operator sends, by type name.
    let (tx, arrived) = mpsc::sync_channel::<(String, Vec<u8>)>(1024);
    let _subscriber = session
        .declare_subscriber(format!("hitl/{FLOW}/py/*"))
        .callback(move |sample| {
            let name = sample.key_expr().as_str().rsplit('/').next().unwrap_or("");
            let _ = tx.send((name.to_owned(), sample.payload().to_bytes().into_owned()));
        })
        .wait()
        .unwrap();

    let wiring = json!({
        "flow": FLOW,
        "operator": "py",
        "inputs": cases.iter().map(|c| (c.name, json!({
            "key": format!("hitl/{FLOW}/rust/{}", c.name),
            "type": c.name,
            "mode": "every",
            "queue": 8,
        }))).collect::<BTreeMap<_, _>>(),
        "outputs": cases.iter().map(|c| (c.name, json!({
            "key": format!("hitl/{FLOW}/py/{}", c.name),
            "type": c.name,
        }))).collect::<BTreeMap<_, _>>(),
        "params": {},
        "zenoh": {
            "mode": "peer",
            "connect": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
            "scouting": { "multicast": { "enabled": false } },
        },
    });
    let python = Command::new(python())
        .arg(repo().join("tests/python/interop_check.py"))
        .env("HITL_NODE", wiring.to_string())
        .env("PYTHONPATH", repo().join("python"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();

    // Rust → Python: each type's two versions once the Python input is there.
    for case in &cases {
        let publisher = session
            .declare_publisher(format!("hitl/{FLOW}/rust/{}", case.name))
            .wait()
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(30);
        while !publisher.matching_status().wait().unwrap().matching() {
            assert!(
                Instant::now() < deadline,
                "{}: Python never subscribed",
                case.name
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        publisher.put(case.plain.clone()).wait().unwrap();
        publisher.put(case.hostile.clone()).wait().unwrap();
    }

    // Python → Rust: each type's two versions, in either order, equal to Rust's own.
    let mut missing: BTreeMap<&str, Vec<String>> = cases
        .iter()
        .map(|c| {
            let plain = (c.describe)(&c.plain).unwrap();
            let hostile = (c.describe)(&c.hostile).unwrap();
            (c.name, vec![plain, hostile])
        })
        .collect();
    let mut problems = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    // Two of each type: stop when all arrived, matching or not.
    for _ in 0..2 * cases.len() {
        let left = deadline.saturating_duration_since(Instant::now());
        let Ok((name, bytes)) = arrived.recv_timeout(left) else {
            break;
        };
        let case = cases.iter().find(|c| c.name == name).unwrap();
        let wanted = missing.get_mut(case.name).unwrap();
        match (case.describe)(&bytes) {
            Ok(got) => match wanted.iter().position(|w| *w == got) {
                Some(index) => {
                    wanted.remove(index);
                }
                None => problems.push(format!("{name}: got {got}\n  wanted one of {wanted:?}")),
            },
            Err(error) => problems.push(format!("{name}: {error}")),
        }
    }

    missing.retain(|_, wanted| !wanted.is_empty());
    if !missing.is_empty() {
        problems.push(format!("never arrived from Python: {missing:?}"));
    }
    let output = python.wait_with_output().unwrap();
    let text = output_text(&output);
    // The Python SDK's output refused a NaN message; had it sent one, it would be here by now
    // (same session, same key, sent before the process ended).
    if let Ok((name, _)) = arrived.try_recv() {
        problems.push(format!(
            "{name}: a third message arrived: the SDK sent a non-finite one"
        ));
    }
    assert!(problems.is_empty(), "{}\n{text}", problems.join("\n"));
    assert!(output.status.success(), "{text}");
    assert!(
        text.contains(&format!(
            "interop: {} types checked, 0 problems",
            cases.len()
        )),
        "{text}"
    );
}
