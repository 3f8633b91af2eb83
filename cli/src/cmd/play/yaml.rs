//! A dataflow model written back out as YAML — what `play` runs and `--dry-run` prints. Built
//! from the parsed [`Dataflow`] (comments are not kept), block style, every string a JSON
//! double-quoted scalar (valid YAML, so nothing needs YAML-specific escaping).

use std::fmt::Write;

use hitl_launch::spec::{Dataflow, Exec, OperatorSpec, RestartPolicy, ALL_OUTPUTS};
use hitl_sdk::InputMode;
use serde_json::{json, Map, Value};

/// The whole flow as one JSON value in the file's own shape.
pub fn flow_value(dataflow: &Dataflow) -> Value {
    let mut top = Map::new();
    top.insert("name".into(), json!(dataflow.name));
    if !dataflow.machines.is_empty() {
        let machines: Map<String, Value> = dataflow
            .machines
            .iter()
            .map(|m| {
                let spec = match &m.agent {
                    Some(agent) => json!({ "agent": agent }),
                    None => json!({}),
                };
                (m.name.clone(), spec)
            })
            .collect();
        top.insert("machines".into(), Value::Object(machines));
    }
    if let Some(zenoh) = &dataflow.zenoh {
        top.insert("zenoh".into(), zenoh.clone());
    }
    let operators: Map<String, Value> = dataflow
        .operators
        .iter()
        .map(|op| (op.id.clone(), operator_value(op)))
        .collect();
    top.insert("operators".into(), Value::Object(operators));
    Value::Object(top)
}

fn operator_value(op: &OperatorSpec) -> Value {
    let mut spec = Map::new();
    match &op.exec {
        Exec::Builtin(kind) => spec.insert("op".into(), json!(kind)),
        Exec::Run(words) => spec.insert("run".into(), json!(words)),
    };
    if !op.inputs.is_empty() {
        let inputs: Map<String, Value> = op
            .inputs
            .iter()
            .map(|input| {
                let from = if input.from_operator == ALL_OUTPUTS {
                    ALL_OUTPUTS.to_owned()
                } else {
                    format!("{}/{}", input.from_operator, input.from_output)
                };
                let long = input.mode.is_some() || input.queue.is_some() || input.r#type.is_some();
                let value = if long {
                    let mut long = Map::new();
                    long.insert("from".into(), json!(from));
                    if let Some(mode) = input.mode {
                        let mode = match mode {
                            InputMode::Latest => "latest",
                            InputMode::Every => "every",
                        };
                        long.insert("mode".into(), json!(mode));
                    }
                    if let Some(queue) = input.queue {
                        long.insert("queue".into(), json!(queue));
                    }
                    if let Some(ty) = &input.r#type {
                        long.insert("type".into(), json!(ty));
                    }
                    Value::Object(long)
                } else {
                    json!(from)
                };
                (input.name.clone(), value)
            })
            .collect();
        spec.insert("inputs".into(), Value::Object(inputs));
    }
    if !op.outputs.is_empty() {
        let outputs: Map<String, Value> = op
            .outputs
            .iter()
            .map(|d| {
                (
                    d.name.clone(),
                    d.r#type.clone().map_or(Value::Null, Value::String),
                )
            })
            .collect();
        spec.insert("outputs".into(), Value::Object(outputs));
    }
    if !op.params.is_null() {
        spec.insert("params".into(), op.params.clone());
    }
    if op.restart.policy != RestartPolicy::Never {
        let policy = match op.restart.policy {
            RestartPolicy::OnFailure => "on-failure",
            _ => "always",
        };
        spec.insert(
            "restart".into(),
            json!({ "policy": policy, "max_restarts": op.restart.max_restarts, "backoff_ms": op.restart.backoff_ms }),
        );
    }
    if op.critical {
        spec.insert("critical".into(), json!(true));
    }
    if let Some(control_path) = op.control_path {
        spec.insert("control_path".into(), json!(control_path));
    }
    if let Some((machine, _)) = &op.machine {
        spec.insert("machine".into(), json!(machine));
    }
    if !op.env.is_empty() {
        spec.insert("env".into(), json!(op.env));
    }
    Value::Object(spec)
}

/// `value` as block-style YAML.
pub fn to_yaml(value: &Value) -> String {
    let mut out = String::new();
    write_value(&mut out, value, 0, true);
    out
}

fn scalar(value: &Value) -> String {
    match value {
        // `${` would be read back as a variable (docs/dataflow.md#overrides): `$${` is its text.
        Value::String(text) if text.contains("${") => {
            Value::String(text.replace("${", "$${")).to_string()
        }
        Value::String(text) if is_plain(text) => text.clone(),
        // A JSON scalar is a YAML flow scalar of the same meaning (strings double-quoted).
        other => other.to_string(),
    }
}

/// A string YAML reads back as the same string without quotes: names, ids, paths.
fn is_plain(text: &str) -> bool {
    let mut chars = text.chars();
    let starts_well = chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_' || c == '/')
        || text.starts_with("./")
        || text.starts_with("../");
    let keyword = ["true", "false", "null", "yes", "no", "on", "off", "y", "n"]
        .iter()
        .any(|k| k.eq_ignore_ascii_case(text));
    starts_well
        && !keyword
        && text.parse::<f64>().is_err()
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./".contains(c))
}

fn write_value(out: &mut String, value: &Value, indent: usize, top: bool) {
    let pad = " ".repeat(indent);
    match value {
        Value::Object(map) if !map.is_empty() => {
            if !top {
                out.push('\n');
            }
            for (key, item) in map {
                let _ = write!(out, "{pad}{}:", scalar(&Value::String(key.clone())));
                write_item(out, item, indent);
            }
        }
        Value::Array(items) if !items.is_empty() => {
            if !top {
                out.push('\n');
            }
            for item in items {
                let _ = write!(out, "{pad}-");
                write_item(out, item, indent);
            }
        }
        other => {
            let _ = writeln!(out, " {}", scalar(other));
        }
    }
}

fn write_item(out: &mut String, item: &Value, indent: usize) {
    match item {
        Value::Object(map) if !map.is_empty() => write_value(out, item, indent + 2, false),
        Value::Array(items) if !items.is_empty() => write_value(out, item, indent + 2, false),
        other => {
            let _ = writeln!(out, " {}", scalar(other));
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use std::path::Path;

    #[test]
    fn a_flow_written_out_parses_back_to_the_same_flow() {
        let text = r#"
name: t
machines: { gcs: {} }
operators:
  ticker: { op: ticker, params: { rate_hz: 100, note: "a: b # c", list: [1, [], {}] } }
  relay:
    run: [python3, "it's.py"]
    inputs: { tick: { from: ticker/tick, mode: every, queue: 8 } }
    outputs: { tick: Tick, raw: }
    restart: on-failure
    env: { A: "1" }
    machine: gcs
  rec: { op: recorder, inputs: { all: "**" }, critical: true }
"#;
        let parsed = hitl_launch::spec::parse_str(Path::new("t.yaml"), text).unwrap();
        let value = super::flow_value(&parsed);
        let yaml = super::to_yaml(&value);
        let again = hitl_launch::spec::parse_str(Path::new("t.yaml"), &yaml)
            .unwrap_or_else(|e| panic!("{e}\n{yaml}"));
        assert_eq!(super::flow_value(&again), value, "{yaml}");
        assert_eq!(
            value["operators"]["ticker"]["params"]["list"],
            serde_json::json!([1, [], {}])
        );
    }
}
