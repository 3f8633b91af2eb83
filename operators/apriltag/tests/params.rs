//! The params' rules, as `hitl-flow check` applies them (and the running operator, before it
//! starts): the library's defaults pass, every absurd value is an error naming its field.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::path::Path;

use hitl_op_apriltag::{AprilTag, AprilTagError, Extractor, Params, TagFamily};
use serde_json::{json, Value};

/// What `hitl-flow check` runs on an apriltag operator's `params:`.
fn check(params: Value) -> Result<(), String> {
    let kind = hitl_sdk::builtin::<AprilTag>();
    (kind.check_params)(&params, Path::new(".")).map_err(|e| format!("{}|{e}", e.path()))
}

fn refused_field(params: Value) -> String {
    let error = check(params.clone()).expect_err(&format!("{params} passed"));
    error.split('|').next().unwrap().to_owned()
}

#[test]
fn the_defaults_and_sensible_settings_pass() {
    check(json!({})).unwrap();
    check(Value::Null).unwrap();
    check(json!({
        "family": "tag25h9", "bits_corrected": 3, "quad_decimate": 1.5, "quad_sigma": -0.8,
        "nthreads": 4, "refine_edges": false, "decode_sharpening": 0.0,
        "min_cluster_pixels": 0, "max_nmaxima": 4, "critical_angle_deg": 0.0,
        "max_line_fit_mse": 0.5, "min_white_black_diff": 255, "deglitch": true, "target_id": 34
    }))
    .unwrap();
    for family in ["tag36h11", "tag25h9", "tag16h5", "tagStandard41h12"] {
        check(json!({ "family": family })).unwrap();
    }
}

#[test]
fn every_absurd_value_names_its_field() {
    let bad = [
        json!({ "bits_corrected": 4 }),
        // Beyond what tag16h5's Hamming distance of 5 can tell apart.
        json!({ "family": "tag16h5", "bits_corrected": 3 }),
        // A 1.2 GB decode table.
        json!({ "bits_corrected": 3 }),
        json!({ "family": "tagStandard41h12", "bits_corrected": 3 }),
        json!({ "quad_decimate": 0.5 }),
        json!({ "quad_decimate": 2.5 }),
        json!({ "quad_decimate": 17.0 }),
        json!({ "quad_decimate": -2.0 }),
        json!({ "quad_decimate": 1e300 }),
        json!({ "quad_sigma": 10.5 }),
        json!({ "quad_sigma": -1e300 }),
        json!({ "nthreads": 0 }),
        json!({ "nthreads": 65 }),
        json!({ "decode_sharpening": -0.1 }),
        json!({ "decode_sharpening": 1e300 }),
        json!({ "min_cluster_pixels": 3_000_000_000u64 }),
        json!({ "max_nmaxima": 3 }),
        json!({ "max_nmaxima": 101 }),
        json!({ "critical_angle_deg": 90.0 }),
        json!({ "critical_angle_deg": -1.0 }),
        json!({ "max_line_fit_mse": 0.0 }),
        json!({ "max_line_fit_mse": 1e300 }),
        json!({ "target_id": 587 }),
        json!({ "family": "tag16h5", "target_id": 30 }),
    ];
    for params in bad {
        let field = params
            .as_object()
            .unwrap()
            .keys()
            .rfind(|k| *k != "family")
            .unwrap()
            .clone();
        assert_eq!(refused_field(params.clone()), field, "{params}");
    }
    // Values of the wrong type, and old or misspelt names, are refused by the strict parse.
    assert_eq!(refused_field(json!({ "nthreads": 300 })), "nthreads");
    assert_eq!(
        refused_field(json!({ "min_white_black_diff": 256 })),
        "min_white_black_diff"
    );
    assert_eq!(refused_field(json!({ "family": "tag36h10" })), "family");
    assert_eq!(refused_field(json!({ "decimate": 2.0 })), "decimate");
}

#[test]
fn the_message_says_the_rule() {
    let message = check(json!({ "bits_corrected": 3 })).unwrap_err();
    assert!(message.contains("decode table"), "{message}");
    let message = check(json!({ "quad_decimate": 2.5 })).unwrap_err();
    assert!(message.contains("1.5 or a whole number"), "{message}");
    let message = check(json!({ "family": "tag16h5", "bits_corrected": 3 })).unwrap_err();
    assert!(message.contains("Hamming distance 5"), "{message}");
}

/// A library user (the sim's benchmarks, a test) who skips `check` gets the same refusal from
/// the extractor, not a detector that would take the process down.
#[test]
fn the_extractor_checks_too() {
    let nan = Params {
        quad_sigma: f32::NAN,
        ..Params::default()
    };
    let error = Extractor::new(&nan).err().unwrap();
    assert!(
        matches!(error, AprilTagError::Params(ref e) if e.path() == "quad_sigma"),
        "{error}"
    );
    let huge = Params {
        family: TagFamily::TagStandard41h12,
        bits_corrected: 3,
        ..Params::default()
    };
    assert!(matches!(
        Extractor::new(&huge),
        Err(AprilTagError::Params(_))
    ));
    for value in [f32::INFINITY, f32::NEG_INFINITY, f32::MIN_POSITIVE / 2.0] {
        let params = Params {
            critical_angle_deg: value,
            max_line_fit_mse: value,
            ..Params::default()
        };
        // A subnormal angle is a valid (tiny) angle, a subnormal error bound a valid bound.
        assert_eq!(params.check().is_ok(), value.is_finite(), "{value}");
    }
}
