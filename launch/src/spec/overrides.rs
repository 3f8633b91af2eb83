//! What the command line changes in a flow before it is validated: `--params FILE`,
//! `--set OP.PARAM=VALUE` and `--var NAME=VALUE` (docs/dataflow.md#overrides).
//!
//! Values are parsed as YAML, as they would be in the file, and applied to the file's YAML
//! before anything is checked: an overridden param passes every check a written one does, and
//! an error about it names where the override came from instead of a line of the flow file.

use std::{fmt, path::Path};

use marked_yaml::Node;

use super::{parse::yaml_options, yaml::loc, Code, Diagnostic, Loc};

/// Everything the command line overrides, in the order it is applied: the `--params` files
/// first, then each `--set`; `--var`s fill the flow's `vars:`.
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    pub(crate) params: Vec<ParamOverride>,
    pub(crate) vars: Vec<VarOverride>,
}

/// One param set from outside the file. `key` is `OP.PARAM[.FIELD...]` as written: operator ids
/// may hold dots, so it is split once the flow's operators are known.
#[derive(Debug, Clone)]
pub(crate) struct ParamOverride {
    pub key: String,
    pub value: Node,
    /// The value as written, for the manifest and `--print-env`.
    pub text: String,
    pub origin: Origin,
}

#[derive(Debug, Clone)]
pub(crate) struct VarOverride {
    pub name: String,
    pub value: Node,
    pub text: String,
}

/// Where an override was written, for error messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// `--set KEY=VALUE` (or `--var`) on the command line.
    CommandLine { flag: &'static str, key: String },
    /// A `--params` file, at this position.
    File { path: String, loc: Loc },
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Origin::CommandLine { flag, key } => write!(f, "{flag} {key} (command line)"),
            Origin::File { path, loc } => {
                write!(f, "{path}:{}:{} (--params)", loc.line, loc.column)
            }
        }
    }
}

impl Overrides {
    /// No overrides: the flow as written.
    pub fn none() -> Self {
        Self::default()
    }

    pub fn is_empty(&self) -> bool {
        self.params.is_empty() && self.vars.is_empty()
    }

    /// Adds `--set OP.PARAM=VALUE`.
    pub fn set(&mut self, arg: &str) -> Result<(), Diagnostic> {
        let (key, text) = split_assignment(
            arg,
            "--set",
            "OP.PARAM=VALUE, e.g. --set policy.model=new.onnx",
        )?;
        if !key.contains('.') || key.starts_with('.') || key.ends_with('.') || key.contains("..") {
            return Err(command_line_error(format!(
                "--set {arg}: '{key}' does not name an operator's param"
            ))
            .hint("write OPERATOR.PARAM (a field inside a param: OPERATOR.PARAM.FIELD)"));
        }
        let value = parse_value(text).map_err(|e| {
            command_line_error(format!("--set {key}: the value '{text}' is not YAML: {e}"))
                .hint("quote a value with YAML's own quotes, e.g. --set 'op.name=\"a: b\"'")
        })?;
        self.params.push(ParamOverride {
            key: key.to_owned(),
            value,
            text: text.to_owned(),
            origin: Origin::CommandLine {
                flag: "--set",
                key: key.to_owned(),
            },
        });
        Ok(())
    }

    /// Adds `--var NAME=VALUE`.
    pub fn var(&mut self, arg: &str) -> Result<(), Diagnostic> {
        let (name, text) = split_assignment(arg, "--var", "NAME=VALUE, e.g. --var world=hard")?;
        let value = parse_value(text).map_err(|e| {
            command_line_error(format!("--var {name}: the value '{text}' is not YAML: {e}"))
        })?;
        self.vars.retain(|v| v.name != name);
        self.vars.push(VarOverride {
            name: name.to_owned(),
            value,
            text: text.to_owned(),
        });
        Ok(())
    }

    /// Adds every param of a `--params` file: a mapping of operator → params, as `param dump`
    /// writes it. Nested mappings merge field by field; any other value replaces the param.
    pub fn params_file(&mut self, path: &Path) -> Result<(), Diagnostic> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| command_line_error(format!("--params {shown}: cannot read it: {e}")))?;
        let root = marked_yaml::parse_yaml_with_options(0, &text, yaml_options()).map_err(|e| {
            command_line_error(format!("--params {shown}: not a YAML mapping: {e}"))
                .hint("write `OPERATOR: { PARAM: VALUE }` per operator (`hitl-flow param dump` writes one)")
        })?;
        let Some(operators) = root.as_mapping() else {
            return Err(command_line_error(format!(
                "--params {shown}: not a mapping of operators"
            )));
        };
        for (op, params) in operators.iter() {
            let Some(params) = params.as_mapping() else {
                return Err(command_line_error(format!(
                    "--params {shown}:{}: operator '{}' must map to its params",
                    loc(op.span()).line,
                    op.as_str()
                ))
                .hint("write `OPERATOR: { PARAM: VALUE }`"));
            };
            for (param, value) in params.iter() {
                self.leaves(&shown, format!("{}.{}", op.as_str(), param.as_str()), value);
            }
        }
        Ok(())
    }

    /// One override per leaf of `value`, so a file's `gains: { p: 2 }` changes only `p`.
    fn leaves(&mut self, file: &str, key: String, value: &Node) {
        match value.as_mapping() {
            Some(fields) if !fields.is_empty() => {
                for (field, inner) in fields.iter() {
                    self.leaves(file, format!("{key}.{}", field.as_str()), inner);
                }
            }
            _ => self.params.push(ParamOverride {
                text: describe_value(value),
                origin: Origin::File {
                    path: file.to_owned(),
                    loc: loc(value.span()),
                },
                key,
                value: value.clone(),
            }),
        }
    }

    /// Each override as one line, `--set policy.model=x.onnx`: what a recording's manifest and
    /// `up --print-env` show.
    pub fn describe(&self) -> Vec<String> {
        let vars = self
            .vars
            .iter()
            .map(|v| format!("--var {}={}", v.name, v.text));
        let params = self.params.iter().map(|p| match &p.origin {
            Origin::CommandLine { .. } => format!("--set {}={}", p.key, p.text),
            Origin::File { path, .. } => format!("--params {path}: {}={}", p.key, p.text),
        });
        vars.chain(params).collect()
    }
}

fn split_assignment<'a>(
    arg: &'a str,
    flag: &str,
    form: &str,
) -> Result<(&'a str, &'a str), Diagnostic> {
    match arg.split_once('=') {
        Some((key, value)) if !key.trim().is_empty() => Ok((key.trim(), value)),
        _ => Err(command_line_error(format!("{flag} {arg}: expected {form}"))),
    }
}

/// A YAML value written on its own, parsed as the same text would be under a key in the file.
fn parse_value(text: &str) -> Result<Node, marked_yaml::LoadError> {
    // The loader only takes a mapping or a list at the top: put the value under a key, indented
    // so that a multi-line value keeps its shape.
    let document = format!("v:\n  {}", text.replace('\n', "\n  "));
    let root = marked_yaml::parse_yaml_with_options(0, document, yaml_options())?;
    Ok(root
        .as_mapping()
        .and_then(|m| m.get_node("v"))
        .cloned()
        .unwrap_or_else(|| Node::from("")))
}

/// A value written on the command line, as YAML reads it, in its JSON form (`param set`): the
/// same reading `--set` gives it.
pub fn yaml_value(text: &str) -> Result<serde_json::Value, String> {
    let node = parse_value(text).map_err(|e| format!("'{text}' is not YAML: {e}"))?;
    Ok(super::yaml::to_json(&node, "", &mut Default::default()))
}

fn describe_value(node: &Node) -> String {
    match node {
        Node::Scalar(s) => s.as_str().to_owned(),
        _ => serde_json::to_string(&super::yaml::to_json(node, "", &mut Default::default()))
            .unwrap_or_default(),
    }
}

pub(crate) fn command_line_error(message: String) -> Diagnostic {
    Diagnostic::new(Code::BadOverride, Loc::default(), message).from_command_line()
}

#[cfg(test)]
mod tests;
