//! The dataflow YAML (spec: `docs/dataflow.md`): parse, validate against the built-in kinds,
//! resolve into per-operator wiring, draw as a graph.
//!
//! Every mistake is reported at once, each as a [`Diagnostic`] with a stable code, the
//! file:line:column and a hint where one is known.

mod diagnostic;
mod file_schema;
mod graph;
mod model;
mod parse;
mod plan;
mod validate;
mod yaml;

use std::path::Path;

pub use diagnostic::{Code, Diagnostic, Diagnostics, Loc};
pub use file_schema::dataflow_json_schema;
pub use graph::{to_dot, to_mermaid};
pub use model::{
    Dataflow, Exec, InputSpec, MachineSpec, OperatorSpec, OutputDecl, Restart, RestartPolicy,
};
pub use parse::{OPERATOR_KEYS, TOP_KEYS};
pub use plan::{plan, PlannedOperator};

use crate::BuiltinKind;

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
    let (dataflow, mut errors) = parse::parse(path, text);
    if let Some(dataflow) = &dataflow {
        errors.extend(validate::validate(dataflow, kinds));
    }
    match dataflow {
        Some(dataflow) if errors.is_empty() => Ok(dataflow),
        _ => Err(Diagnostics::new(path, text, errors)),
    }
}
