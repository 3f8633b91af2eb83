#![allow(clippy::unwrap_used, clippy::expect_used, reason = "tests")]
//! Loading models with the real ONNX Runtime: the contract is checked, and each kind of bad model
//! is refused with its reason. Models come from tests/fixtures/models/make_models.py.

use std::path::{Path, PathBuf};

use hitl_op_policy::{Contract, Model, ModelError};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the fixture script once per test binary into target/fixtures/models.
fn models() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("hitl-policy-models-{}", std::process::id()));
        let status = std::process::Command::new(root().join(".venv/bin/python"))
            .arg(root().join("tests/fixtures/models/make_models.py"))
            .arg(&dir)
            .status()
            .expect("run scripts/setup first: .venv/bin/python is missing");
        assert!(status.success());
        dir
    })
    .clone()
}

fn load(name: &str) -> Result<Model, ModelError> {
    let bytes = std::fs::read(models().join(name)).unwrap();
    Model::load(&bytes, &Contract::default(), name)
}

#[test]
fn a_valid_model_loads_and_answers() {
    let mut model = load("a.onnx").unwrap();
    assert_eq!(model.id.len(), 12);
    assert_eq!(model.name, "policy-a");
    let out = model.infer(&[0.1; 8]).unwrap();
    assert_eq!(out.len(), 3);
    assert!(out.iter().all(|v| v.is_finite()));
    // Same input, same answer; another model, another answer.
    assert_eq!(out, model.infer(&[0.1; 8]).unwrap());
    let mut other = load("b.onnx").unwrap();
    assert_ne!(out, other.infer(&[0.1; 8]).unwrap());
    assert_ne!(model.id, other.id);
}

#[test]
fn bad_models_are_refused_with_the_reason() {
    let reason = |name| load(name).unwrap_err().to_string();
    let wrong = reason("wrong-shape.onnx");
    assert!(
        wrong.contains("shape [1, 9]") && wrong.contains("[1, 8]"),
        "{wrong}"
    );
    let nan = reason("nan.onnx");
    assert!(nan.contains("NaN"), "{nan}");
    let truncated = reason("truncated.onnx");
    assert!(
        truncated.contains("not a loadable ONNX model"),
        "{truncated}"
    );
    let text = reason("not-onnx.onnx");
    assert!(text.contains("not a loadable ONNX model"), "{text}");
}

#[test]
fn the_declared_contract_must_match_the_model() {
    let bytes = std::fs::read(models().join("a.onnx")).unwrap();
    let mut contract = Contract::default();
    contract.output.name = "velocity".into();
    let error = Model::load(&bytes, &contract, "a.onnx")
        .unwrap_err()
        .to_string();
    assert!(
        error.contains("named 'action'") && error.contains("'velocity'"),
        "{error}"
    );
}
