use std::path::Path;

use crate::spec::{parse_str_with, Code, Overrides};

const FLOW: &str = "name: f
vars:
  world: easy
  seed: 7
  model:
operators:
  sim:
    op: sim
    params:
      world: ../configs/worlds/${world}.yaml
      seed: ${seed}
      note: cost $$5, literal $${world}
  policy:
    op: policy
    params: { model: '${model}' }
";

fn parsed(vars: &[&str]) -> Result<crate::spec::Dataflow, crate::spec::Diagnostics> {
    let mut overrides = Overrides::none();
    for var in vars {
        overrides.var(var).unwrap();
    }
    parse_str_with(Path::new("f.yaml"), FLOW, &overrides)
}

#[test]
fn a_whole_value_keeps_its_type_and_a_part_is_spliced_in() {
    let flow = parsed(&["model=a.onnx"]).unwrap();
    let sim = &flow.operator("sim").unwrap().params;
    assert_eq!(sim["world"], "../configs/worlds/easy.yaml");
    assert_eq!(sim["seed"], 7);
    assert_eq!(sim["note"], "cost $$5, literal ${world}");
    assert_eq!(flow.operator("policy").unwrap().params["model"], "a.onnx");
}

#[test]
fn the_command_line_replaces_a_default() {
    let flow = parsed(&["world=hard", "seed=2", "model=b.onnx"]).unwrap();
    let sim = &flow.operator("sim").unwrap().params;
    assert_eq!(sim["world"], "../configs/worlds/hard.yaml");
    assert_eq!(sim["seed"], 2);
    assert_eq!(flow.overrides[0], "--var world=hard");
}

#[test]
fn a_variable_without_a_default_must_be_given() {
    let error = parsed(&[]).unwrap_err();
    let e = &error.errors[0];
    assert_eq!((e.code, e.loc.line), (Code::UnknownVariable, 15));
    assert_eq!(
        e.hint.as_deref(),
        Some("give it one on the command line: --var model=VALUE")
    );
}

#[test]
fn an_undeclared_var_on_the_command_line_is_refused_with_a_guess() {
    let error = parsed(&["model=a.onnx", "wrold=hard"]).unwrap_err();
    let e = &error.errors[0];
    assert_eq!(e.code, Code::BadOverride);
    assert_eq!(e.hint.as_deref(), Some("did you mean 'world'?"));
}

#[test]
fn an_unknown_reference_in_the_file_names_its_line() {
    let text = FLOW.replace("${seed}", "${sed}");
    let mut overrides = Overrides::none();
    overrides.var("model=a").unwrap();
    let error = parse_str_with(Path::new("f.yaml"), &text, &overrides).unwrap_err();
    let e = &error.errors[0];
    assert_eq!((e.code, e.loc.line), (Code::UnknownVariable, 11));
    assert_eq!(e.hint.as_deref(), Some("did you mean 'seed'?"));
}
