//! The dataflow YAML (spec: `docs/dataflow.md`): parse, validate against the built-in kinds,
//! resolve into per-operator wiring, draw as a graph.
//!
//! Every mistake is reported at once, each as a [`Diagnostic`] with a stable code, the
//! file:line:column and a hint where one is known.

mod apply;
mod clock;
mod diagnostic;
mod expand;
mod file_schema;
mod graph;
mod model;
mod overrides;
mod parse;
mod plan;
mod validate;
mod vars;
mod yaml;

use std::path::Path;

pub use diagnostic::{Code, Diagnostic, Diagnostics, Loc};
pub use expand::ALL_OUTPUTS;
pub use file_schema::dataflow_json_schema;
pub use graph::{to_dot, to_mermaid};
pub use model::{
    Clock, Dataflow, Exec, InputSpec, MachineSpec, OperatorSpec, OutputDecl, Restart, RestartPolicy,
};
pub use overrides::{yaml_value, Origin, Overrides};
pub use parse::{OPERATOR_KEYS, TOP_KEYS};
pub use plan::{plan, PlannedOperator};
pub(crate) use validate::{param_diagnostic, resolve_program};

use hitl_sdk::BuiltinKind;

/// Reads, parses and validates a dataflow file.
pub fn load(path: &Path, kinds: &[BuiltinKind]) -> Result<Dataflow, Diagnostics> {
    load_with(path, kinds, &Overrides::none())
}

/// Reads a dataflow file, applies the command line's `overrides` and validates the result.
pub fn load_with(
    path: &Path,
    kinds: &[BuiltinKind],
    overrides: &Overrides,
) -> Result<Dataflow, Diagnostics> {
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
    load_str_with(path, &text, kinds, overrides)
}

/// Parses and validates dataflow text; `path` names it in errors and anchors relative paths.
pub fn load_str(path: &Path, text: &str, kinds: &[BuiltinKind]) -> Result<Dataflow, Diagnostics> {
    load_str_with(path, text, kinds, &Overrides::none())
}

/// [`load_str`] with the command line's `overrides` applied first.
pub fn load_str_with(
    path: &Path,
    text: &str,
    kinds: &[BuiltinKind],
    overrides: &Overrides,
) -> Result<Dataflow, Diagnostics> {
    let (mut dataflow, mut errors) = parse::parse(path, text, overrides);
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
    parse_str_with(path, text, &Overrides::none())
}

/// [`parse_str`] with the command line's `overrides` applied first.
pub fn parse_str_with(
    path: &Path,
    text: &str,
    overrides: &Overrides,
) -> Result<Dataflow, Diagnostics> {
    match parse::parse(path, text, overrides) {
        (Some(dataflow), errors) if errors.is_empty() => Ok(dataflow),
        (_, errors) => Err(Diagnostics::new(path, text, errors)),
    }
}
