//! Every message type survives CBOR encode → decode unchanged, and its JSON form fits its schema's
//! top-level shape; garbage never panics the decoder.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use hitl_schemas::*;
use proptest::prelude::*;

fn header() -> Header {
    Header {
        seq: 42,
        stamp_ns: 1_765_000_000_123_456_789,
        stream: 0x5eed_0000_0000_0001,
    }
}

fn roundtrip<M: Message + PartialEq + std::fmt::Debug>(message: M) {
    let bytes = encode(&message).unwrap();
    let back: M = decode(&bytes).unwrap();
    assert_eq!(back, message, "{} did not round-trip", M::TYPE_NAME);
    let entry = registry::lookup(M::TYPE_NAME).unwrap();
    let json = entry.decode_json(&bytes).unwrap();
    assert_eq!(
        json["header"]["seq"],
        42,
        "{}: header missing in JSON form",
        M::TYPE_NAME
    );
    let schema = entry.json_schema();
    let properties = schema["properties"].as_object().unwrap();
    for key in json.as_object().unwrap().keys() {
        assert!(
            properties.contains_key(key),
            "{}: field {key} not in schema",
            M::TYPE_NAME
        );
    }
}

#[test]
fn every_type_roundtrips() {
    let velocity = Velocity {
        vx_m_s: 0.5,
        vy_m_s: -0.25,
        vz_m_s: 0.0,
        yaw_rate_rad_s: 0.1,
    };
    roundtrip(Tick {
        header: header(),
        count: 7,
        payload: vec![1, 2, 3].into(),
    });
    roundtrip(Image {
        header: header(),
        width: 2,
        height: 1,
        encoding: ImageEncoding::Rgb8,
        data: vec![0, 1, 2, 3, 4, 5].into(),
        chain: chain(),
    });
    roundtrip(Imu {
        header: header(),
        accel_m_s2: [0.0, 0.0, 9.81],
        gyro_rad_s: [0.1, 0.2, 0.3],
    });
    roundtrip(Pose {
        header: header(),
        position_m: [1.0, 2.0, 3.0],
        orientation: [1.0, 0.0, 0.0, 0.0],
    });
    roundtrip(Gaze {
        header: header(),
        x: 0.5,
        y: 0.25,
        valid: true,
        confidence: 0.9,
    });
    roundtrip(FilteredGaze {
        header: header(),
        x: 0.5,
        y: 0.25,
        valid: true,
        label: GazeLabel::Fixation,
        fixation: u64::MAX,
        velocity_deg_s: 12.5,
    });
    roundtrip(VehicleState {
        header: header(),
        mode: FlightMode::Velocity,
        velocity_body_m_s: [0.1, 0.0, 0.0],
        altitude_m: 1.5,
        battery_fraction: 0.8,
        last_command_source: ControlSource::Policy,
        watchdog_active: false,
        episode_id: 4,
        collided: true,
        command_stamp_ns: 41,
        command_handled_ns: u64::MAX,
    });
    roundtrip(VehicleCommand {
        header: header(),
        mode: FlightMode::Velocity,
        velocity,
        source: ControlSource::Human,
        chain: chain(),
    });
    roundtrip(TagDetections {
        header: header(),
        image_seq: 41,
        image_width: 640,
        image_height: 480,
        detections: vec![TagDetection {
            id: 3,
            family: "tag36h11".into(),
            corners_px: [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]],
            center_px: [4.0, 5.0],
            decision_margin: 80.5,
        }],
    });
    roundtrip(Features {
        header: header(),
        source_seq: 41,
        values: vec![0.1; 8],
        names: (0..8).map(|i| format!("c{i}")).collect(),
        valid: true,
        chain: chain(),
    });
    roundtrip(PolicyAction {
        header: header(),
        action: vec![0.0, 1.0, 0.0],
        model_id: "0123456789ab".into(),
        input_seq: 40,
        inference_us: 35,
        uncertainty: Some(0.2),
        chain: Chain::default(),
    });
    roundtrip(PolicyInfo {
        header: header(),
        model_id: "0123456789ab".into(),
        model_name: "goto-tag".into(),
        input_names: vec!["features".into()],
        output_names: vec!["action".into()],
        loaded_at_ns: 5,
        shadow_model_id: None,
    });
    roundtrip(ModelFile {
        header: header(),
        model_id: "0123456789ab".into(),
        model_name: "goto-tag".into(),
        source: "policies/goto-tag.onnx".into(),
        onnx: vec![8u8, 1, 18, 0, 255].into(),
    });
    roundtrip(HumanInput {
        header: header(),
        axes: vec![0.0, 0.5, -0.5, 1.0],
        buttons: vec![true, false],
        deadman: true,
        estop: false,
        chain: chain(),
    });
    roundtrip(TaskStatus {
        header: header(),
        episode_id: 3,
        outcome: TaskOutcome::Success,
        elapsed_s: 12.5,
        detail: "tag area 0.21 > 0.2".into(),
    });
    roundtrip(EpisodeEvent {
        header: header(),
        episode_id: 3,
        kind: EpisodeEventKind::Ended,
        outcome: TaskOutcome::Collision,
        episode_kind: EpisodeKind::Rollout,
        cause: InterventionCause::None,
    });
    roundtrip(ControlTick {
        header: header(),
        tick_id: 9,
        state: "autonomous".into(),
        episode_id: 3,
        source: ControlSource::Policy,
        deadman: true,
        human_command: Velocity::default(),
        policy_command: Some(velocity),
        executed_command: velocity,
        intervention: false,
        intervention_cause: InterventionCause::None,
        episode_kind: Some(EpisodeKind::Rollout),
        human_stamp_ns: 5,
        human_received_ns: 6,
        command_seq: 7,
        command_chain: chain(),
    });
}

fn chain() -> Chain {
    Chain::starting(1).extended(Hop {
        operator: "sim".into(),
        seq: 2,
        received_ns: 0,
        sent_ns: 3,
    })
}

#[test]
fn registry_covers_every_type_once() {
    let names = registry::names();
    let mut unique = names.clone();
    unique.sort_unstable();
    unique.dedup();
    assert_eq!(unique.len(), names.len(), "duplicate type names: {names:?}");
    assert_eq!(names.len(), 17);
    assert!(registry::lookup("Nope").is_none());
}

#[test]
fn wrong_type_is_an_error_naming_the_type() {
    let bytes = encode(&Tick::default()).unwrap();
    let err = decode::<Image>(&bytes).unwrap_err();
    assert!(err.to_string().contains("Image"), "{err}");
}

proptest! {
    // The fuzz target (schemas/fuzz) explores deeper; this keeps the property in every test run.
    #[test]
    fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
        for entry in registry::all() {
            let _ = entry.decode_json(&bytes);
        }
    }

    #[test]
    fn truncated_messages_are_errors(cut in 0usize..40) {
        let bytes = encode(&VehicleCommand::default()).unwrap();
        let cut = cut.min(bytes.len() - 1);
        prop_assert!(decode::<VehicleCommand>(&bytes[..cut]).is_err());
    }
}

#[test]
fn a_message_longer_than_its_type_may_be_is_refused_unread() {
    let huge = HumanInput {
        axes: vec![0.0; 1_000_000],
        ..HumanInput::default()
    };
    let bytes = encode(&huge).unwrap();
    let error = decode::<HumanInput>(&bytes).unwrap_err();
    assert!(
        error.reason.contains("longer than a HumanInput may be"),
        "{error}"
    );
    let parts = [bytes::Bytes::from(bytes)];
    assert!(decode_parts::<HumanInput>(&parts).is_err());
    // Images may be large.
    let image = Image {
        width: 2000,
        height: 1000,
        data: vec![0; 2_000_000].into(),
        ..Image::default()
    };
    assert_eq!(decode::<Image>(&encode(&image).unwrap()).unwrap(), image);
}
