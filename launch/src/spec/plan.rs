//! A validated [`Dataflow`] → what the launcher starts: per operator, its command line and the
//! [`Wiring`] it finds in its environment.

use std::{
    collections::BTreeMap,
    path::{Path, PathBuf},
};

use hitl_sdk::{
    keys,
    wiring::{
        InputWiring, OutputWiring, Wiring, DATAFLOW_ENV_VAR, FLOW_OVERRIDES_ENV_VAR,
        FLOW_PARAMS_ENV_VAR,
    },
    BuiltinKind, InputMode,
};

use super::model::*;

/// Queue length of `every` inputs unless the YAML sets `queue:`.
pub const DEFAULT_QUEUE: usize = 1024;

#[derive(Debug, Clone)]
pub struct PlannedOperator {
    pub id: String,
    /// Program and arguments.
    pub command: Vec<String>,
    /// Working directory: the dataflow's directory, so relative paths in params work.
    pub cwd: PathBuf,
    pub env: BTreeMap<String, String>,
    pub wiring: Wiring,
    pub restart: Restart,
    pub critical: bool,
    /// Run with real-time scheduling where allowed ([`crate::Operator::CONTROL_PATH`]).
    pub realtime: bool,
}

/// Resolves every operator; the result is in dependency order (producers before consumers,
/// file order where a cycle leaves no choice). `self_exe` is the `hitl-flow` that runs built-ins.
pub fn plan(
    dataflow: &Dataflow,
    kinds: &[BuiltinKind],
    self_exe: &Path,
    zenoh: &serde_json::Value,
) -> Vec<PlannedOperator> {
    let kind_of = |op: &OperatorSpec| super::validate::kind_of(kinds, op);
    let outputs_of = |op: &OperatorSpec| -> BTreeMap<String, OutputWiring> {
        super::validate::outputs_of(kinds, op)
            .unwrap_or_default()
            .into_iter()
            .map(|(name, ty)| {
                (
                    name.clone(),
                    OutputWiring {
                        key: keys::data(&dataflow.name, &op.id, &name),
                        r#type: ty,
                    },
                )
            })
            .collect()
    };
    // Absolute: operators run with the dataflow's directory as their working directory, so a
    // relative program path must not be resolved against it twice.
    let base = std::path::absolute(dataflow.base_dir()).unwrap_or_else(|_| dataflow.base_dir());
    let file = std::path::absolute(&dataflow.path).unwrap_or_else(|_| dataflow.path.clone());
    let flow_params = serde_json::Value::Object(
        dataflow
            .operators
            .iter()
            .map(|op| (op.id.clone(), op.params.clone()))
            .collect(),
    )
    .to_string();
    let overrides = serde_json::Value::from(dataflow.overrides.clone()).to_string();
    let planned = dataflow.operators.iter().map(|op| {
        let kind = kind_of(op);
        let inputs = op
            .inputs
            .iter()
            .map(|input| {
                let port =
                    kind.and_then(|k| (k.inputs)().into_iter().find(|p| p.name == input.name));
                let produced = dataflow
                    .operator(&input.from_operator)
                    .and_then(|p| outputs_of(p).remove(&input.from_output))
                    .and_then(|o| o.r#type);
                let wiring = InputWiring {
                    key: keys::data(&dataflow.name, &input.from_operator, &input.from_output),
                    r#type: produced.or_else(|| input.r#type.clone()),
                    mode: input
                        .mode
                        .or(port.map(|p| p.mode))
                        .unwrap_or(InputMode::Every),
                    queue: input.queue.unwrap_or(DEFAULT_QUEUE),
                };
                (input.name.clone(), wiring)
            })
            .collect();
        let command = match &op.exec {
            Exec::Builtin(kind) => vec![self_exe.display().to_string(), "op".into(), kind.clone()],
            Exec::Run(words) => {
                let mut words = words.clone();
                if let Some(program) = words.first_mut() {
                    if let Some(path) = super::validate::resolve_program(&base, program) {
                        *program = path.display().to_string();
                    }
                }
                words
            }
        };
        PlannedOperator {
            id: op.id.clone(),
            command,
            cwd: base.clone(),
            env: {
                let mut env = op.env.clone();
                env.insert(DATAFLOW_ENV_VAR.into(), file.display().to_string());
                env.insert(FLOW_PARAMS_ENV_VAR.into(), flow_params.clone());
                if !dataflow.overrides.is_empty() {
                    env.insert(FLOW_OVERRIDES_ENV_VAR.into(), overrides.clone());
                }
                env
            },
            wiring: Wiring {
                flow: dataflow.name.clone(),
                operator: op.id.clone(),
                inputs,
                outputs: outputs_of(op),
                params: op.params.clone(),
                zenoh: zenoh.clone(),
            },
            restart: op.restart,
            critical: op.critical,
            realtime: op
                .control_path
                .unwrap_or_else(|| kind_of(op).is_some_and(|k| k.control_path)),
        }
    });
    let mut planned: Vec<PlannedOperator> = planned.collect();
    if let Some(clock) = super::clock::wiring(dataflow, kinds, &planned, hitl_sdk::wall_ns()) {
        let clock = serde_json::to_string(&clock).unwrap_or_default();
        for op in &mut planned {
            op.env
                .insert(hitl_sdk::flow_time::ENV_VAR.into(), clock.clone());
        }
    }
    dependency_order(dataflow, planned)
}

fn dependency_order(
    dataflow: &Dataflow,
    mut planned: Vec<PlannedOperator>,
) -> Vec<PlannedOperator> {
    let mut ordered = Vec::with_capacity(planned.len());
    let mut placed: Vec<String> = Vec::new();
    while !planned.is_empty() {
        let ready = planned.iter().position(|p| {
            dataflow.operator(&p.id).is_none_or(|op| {
                op.inputs.iter().all(|i| {
                    i.from_operator == op.id
                        || placed.contains(&i.from_operator)
                        || !planned.iter().any(|q| q.id == i.from_operator)
                })
            })
        });
        // A cycle: take the first remaining operator in file order.
        let next = planned.remove(ready.unwrap_or(0));
        placed.push(next.id.clone());
        ordered.push(next);
    }
    ordered
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use std::path::Path;

    use crate::spec::load_str;

    /// Which operators of `yaml` would run at real-time priority.
    fn realtime(yaml: &str) -> Vec<(String, bool)> {
        let dataflow = load_str(Path::new("test.yaml"), yaml, &[]).unwrap();
        super::plan(
            &dataflow,
            &[],
            Path::new("hitl-flow"),
            &serde_json::json!({}),
        )
        .into_iter()
        .map(|op| (op.id, op.realtime))
        .collect()
    }

    #[test]
    fn a_run_operator_is_on_the_control_path_only_when_it_says_so() {
        let yaml = "\
name: t
operators:
  driver: { run: /bin/true, control_path: true }
  logger: { run: /bin/true }
  quiet: { run: /bin/true, control_path: false }
";
        let mut got = realtime(yaml);
        got.sort();
        assert_eq!(
            got,
            [
                ("driver".to_owned(), true),
                ("logger".to_owned(), false),
                ("quiet".to_owned(), false)
            ]
        );
    }
}
