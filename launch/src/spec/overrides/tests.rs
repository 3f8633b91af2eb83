use std::path::Path;

use super::Overrides;
use crate::spec::{parse_str_with, Code};

const FLOW: &str = "name: f
operators:
  policy:
    op: policy
    params:
      model: a.onnx
      gains: { p: 1, i: 2 }
  uav1.sim:
    op: sim
";

fn parsed(overrides: &Overrides) -> crate::spec::Dataflow {
    parse_str_with(Path::new("f.yaml"), FLOW, overrides).unwrap()
}

fn set(args: &[&str]) -> Overrides {
    let mut overrides = Overrides::none();
    for arg in args {
        overrides.set(arg).unwrap();
    }
    overrides
}

#[test]
fn a_set_value_is_yaml_and_replaces_the_files() {
    let flow = parsed(&set(&[
        "policy.model=b.onnx",
        "policy.gains.p=2.5",
        "uav1.sim.seed=7",
    ]));
    let policy = flow.operator("policy").unwrap();
    assert_eq!(policy.params["model"], "b.onnx");
    assert_eq!(
        policy.params["gains"],
        serde_json::json!({ "p": 2.5, "i": 2 })
    );
    assert_eq!(flow.operator("uav1.sim").unwrap().params["seed"], 7);
    assert_eq!(
        flow.overrides,
        [
            "--set policy.model=b.onnx",
            "--set policy.gains.p=2.5",
            "--set uav1.sim.seed=7"
        ]
    );
    assert!(policy.param_origins.contains_key("gains.p"));
}

#[test]
fn the_later_override_wins_and_a_mapping_value_replaces_the_whole_param() {
    let flow = parsed(&set(&[
        "policy.model=b.onnx",
        "policy.model=c.onnx",
        "policy.gains={d: 3}",
    ]));
    let policy = flow.operator("policy").unwrap();
    assert_eq!(policy.params["model"], "c.onnx");
    assert_eq!(policy.params["gains"], serde_json::json!({ "d": 3 }));
}

#[test]
fn quoted_values_stay_text_and_multi_line_values_keep_their_shape() {
    let flow = parsed(&set(&["policy.model='7'", "policy.list=- 1\n- 2"]));
    let policy = flow.operator("policy").unwrap();
    assert_eq!(policy.params["model"], "7");
    assert_eq!(policy.params["list"], serde_json::json!([1, 2]));
}

#[test]
fn an_unknown_operator_is_named_with_a_guess_and_the_command_line() {
    let Err(error) = parse_str_with(Path::new("f.yaml"), FLOW, &set(&["polcy.model=x"])) else {
        panic!("an override of no operator was accepted");
    };
    let e = &error.errors[0];
    assert_eq!(e.code, Code::BadOverride);
    assert_eq!(
        e.origin.as_deref(),
        Some("--set polcy.model (command line)")
    );
    assert_eq!(e.hint.as_deref(), Some("did you mean 'policy'?"));
    assert!(
        error
            .to_string()
            .contains("--> --set polcy.model (command line)"),
        "{error}"
    );
}

#[test]
fn malformed_sets_are_refused_before_the_flow_is_read() {
    let mut overrides = Overrides::none();
    for bad in [
        "policy",
        "policy.model",
        ".x=1",
        "policy.=1",
        "=1",
        "policy.a..b=1",
    ] {
        let error = overrides.set(bad).expect_err(bad);
        assert_eq!(error.code, Code::BadOverride, "{bad}");
        assert_eq!(error.origin.as_deref(), Some("the command line"));
    }
    assert!(
        overrides.set("policy.model=").is_ok(),
        "an empty value is YAML's null"
    );
}

#[test]
fn a_field_inside_a_single_value_is_refused() {
    let Err(error) = parse_str_with(Path::new("f.yaml"), FLOW, &set(&["policy.model.x=1"])) else {
        panic!("a field inside a text param was accepted");
    };
    assert!(
        error.errors[0]
            .message
            .contains("param 'model' is a single value"),
        "{error}"
    );
}

#[test]
fn a_params_file_merges_field_by_field_and_names_its_lines() {
    let dir = scratch("merge");
    let file = dir.join("p.yaml");
    std::fs::write(&file, "policy:\n  gains: { p: 9 }\n  model: z.onnx\n").unwrap();
    let mut overrides = Overrides::none();
    overrides.params_file(&file).unwrap();
    let flow = parsed(&overrides);
    let policy = flow.operator("policy").unwrap();
    assert_eq!(
        policy.params["gains"],
        serde_json::json!({ "p": 9, "i": 2 })
    );
    assert_eq!(policy.params["model"], "z.onnx");
    let origin = policy.param_origins["model"].to_string();
    assert!(origin.ends_with("p.yaml:3:10 (--params)"), "{origin}");
}

#[test]
fn a_params_file_that_is_not_a_mapping_of_operators_is_refused() {
    let dir = scratch("refused");
    let file = dir.join("p.yaml");
    std::fs::write(&file, "policy: 3\n").unwrap();
    let error = Overrides::none().params_file(&file).unwrap_err();
    assert!(
        error
            .message
            .contains("operator 'policy' must map to its params"),
        "{}",
        error.message
    );
    let missing = Overrides::none()
        .params_file(&dir.join("nope.yaml"))
        .unwrap_err();
    assert!(missing.message.contains("cannot read it"));
}

fn scratch(test: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("hitl-overrides-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
