//! The dataflow YAML (spec: `docs/dataflow.md`): parse, validate against the built-in kinds,
//! resolve into per-operator wiring, draw as a graph.
//!
//! Every mistake is reported at once, each as a [`Diagnostic`] with a stable code, the
//! file:line:column and a hint where one is known.

mod diagnostic;
mod expand;
mod file_schema;
mod graph;
mod model;
mod parse;
mod plan;
mod validate;
mod yaml;

use std::path::Path;

pub use diagnostic::{Code, Diagnostic, Diagnostics, Loc};
pub use expand::ALL_OUTPUTS;
pub use file_schema::dataflow_json_schema;
pub use graph::{to_dot, to_mermaid};
pub use model::{
    Dataflow, Exec, InputSpec, MachineSpec, OperatorSpec, OutputDecl, Restart, RestartPolicy,
};
pub use parse::{OPERATOR_KEYS, TOP_KEYS};
pub use plan::{plan, PlannedOperator};
pub(crate) use validate::resolve_program;

use hitl_sdk::BuiltinKind;

/// Reads, parses and validates a dataflow file.
pub fn load(path: &Path, kinds: &[BuiltinKind]) -> Result<Dataflow, Diagnostics> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        Diagnostics::single(
            path,
            "",
            Diagnostic::new(
                Code::Io,
                Loc::default(),
                format!("cannot read {}: {e}", path.display()),
            ),
        )
    })?;
    load_str(path, &text, kinds)
}

/// Parses and validates dataflow text; `path` names it in errors and anchors relative paths.
pub fn load_str(path: &Path, text: &str, kinds: &[BuiltinKind]) -> Result<Dataflow, Diagnostics> {
    let (mut dataflow, mut errors) = parse::parse(path, text);
    if let Some(dataflow) = &mut dataflow {
        expand::expand_all_outputs(dataflow, kinds);
        errors.extend(validate::validate(dataflow, kinds));
    }
    match dataflow {
        Some(dataflow) if errors.is_empty() => Ok(dataflow),
        _ => Err(Diagnostics::new(path, text, errors)),
    }
}

/// Parses dataflow text without validating it against any kinds: what an operator reads of the
/// flow it runs in (the recorder keeps every operator's params), knowing no kinds.
pub fn parse_str(path: &Path, text: &str) -> Result<Dataflow, Diagnostics> {
    match parse::parse(path, text) {
        (Some(dataflow), errors) if errors.is_empty() => Ok(dataflow),
        (_, errors) => Err(Diagnostics::new(path, text, errors)),
    }
}
