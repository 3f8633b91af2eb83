//! `vars:` and `${name}`: a flow's values that the command line may change (`--var NAME=VALUE`).
//!
//! A value that is exactly `${name}` becomes the variable's value with its type (a number stays
//! a number, a mapping a mapping); inside a longer text it is spliced in as text. `$${` writes a
//! literal `${`. Only values are substituted, never keys (operator ids, param names).

use std::collections::BTreeMap;

use marked_yaml::{types::MarkedScalarNode, Node};

use super::{
    diagnostic::did_you_mean,
    overrides::{command_line_error, VarOverride},
    yaml::{loc, node_loc},
    Code, Diagnostic,
};

/// Takes `vars:` out of the flow, applies `--var`s to it, and substitutes every `${name}`.
pub(crate) fn substitute(root: &mut Node, overrides: &[VarOverride]) -> Vec<Diagnostic> {
    let mut errors = Vec::new();
    let declared = declared_vars(root, &mut errors);
    let mut values: BTreeMap<String, Option<Node>> = declared.clone();
    for var in overrides {
        if !declared.contains_key(&var.name) {
            let hint =
                did_you_mean(&var.name, declared.keys().map(String::as_str)).unwrap_or_else(|| {
                    match declared.is_empty() {
                        true => "the flow declares no `vars:`; a --var fills one of them".into(),
                        false => format!(
                            "its vars: {}",
                            declared.keys().cloned().collect::<Vec<_>>().join(", ")
                        ),
                    }
                });
            errors.push(
                command_line_error(format!(
                    "--var {}: the flow has no variable '{}'",
                    var.name, var.name
                ))
                .hint(hint),
            );
            continue;
        }
        values.insert(var.name.clone(), Some(var.value.clone()));
    }
    if let Some(top) = root.as_mapping_mut() {
        for (key, value) in top.iter_mut() {
            if key.as_str() != "vars" {
                substitute_node(value, &values, &mut errors);
            }
        }
    }
    errors
}

/// `vars:` as written: name → default value (`None`: no default, the command line must give it).
fn declared_vars(root: &Node, errors: &mut Vec<Diagnostic>) -> BTreeMap<String, Option<Node>> {
    let Some(vars) = root.as_mapping().and_then(|m| m.get_node("vars")) else {
        return BTreeMap::new();
    };
    let Some(map) = vars.as_mapping() else {
        errors.push(Diagnostic::new(
            Code::InvalidValue,
            node_loc(vars),
            "`vars:` must be a mapping of NAME: DEFAULT",
        ));
        return BTreeMap::new();
    };
    map.iter()
        .map(|(name, value)| {
            let default = value
                .as_scalar()
                .is_none_or(|s| !s.as_str().is_empty() || !s.may_coerce())
                .then(|| value.clone());
            (name.as_str().to_owned(), default)
        })
        .collect()
}

fn substitute_node(
    node: &mut Node,
    values: &BTreeMap<String, Option<Node>>,
    errors: &mut Vec<Diagnostic>,
) {
    match node {
        Node::Scalar(scalar) => {
            if let Some(replacement) = substitute_scalar(scalar, values, errors) {
                *node = replacement;
            }
        }
        Node::Sequence(items) => items
            .iter_mut()
            .for_each(|item| substitute_node(item, values, errors)),
        Node::Mapping(map) => map
            .iter_mut()
            .for_each(|(_, value)| substitute_node(value, values, errors)),
    }
}

/// The node `scalar` becomes, or `None` when it has no `${`.
fn substitute_scalar(
    scalar: &MarkedScalarNode,
    values: &BTreeMap<String, Option<Node>>,
    errors: &mut Vec<Diagnostic>,
) -> Option<Node> {
    let text = scalar.as_str();
    if !text.contains("${") {
        return None;
    }
    let at = loc(scalar.span());
    let lookup = |name: &str, errors: &mut Vec<Diagnostic>| -> Option<Node> {
        match values.get(name) {
            Some(Some(value)) => Some(value.clone()),
            Some(None) => {
                errors.push(
                    Diagnostic::new(
                        Code::UnknownVariable,
                        at,
                        format!("variable '{name}' has no value"),
                    )
                    .hint(format!(
                        "give it one on the command line: --var {name}=VALUE"
                    )),
                );
                None
            }
            None => {
                let hint = did_you_mean(name, values.keys().map(String::as_str)).unwrap_or_else(|| {
                    "declare it under `vars:` at the top of the flow (`$${` writes a literal `${`)".into()
                });
                errors.push(
                    Diagnostic::new(
                        Code::UnknownVariable,
                        at,
                        format!("'${{{name}}}' names no variable of the flow's `vars:`"),
                    )
                    .hint(hint),
                );
                None
            }
        }
    };
    // A whole value: the variable's value, with its type, where the reference stood.
    if let Some(name) = whole_reference(text) {
        let mut value = lookup(name, errors)?;
        *value.span_mut() = *scalar.span();
        return Some(value);
    }
    let mut out = String::new();
    let mut rest = text;
    while let Some(start) = rest.find('$') {
        out.push_str(&rest[..start]);
        let after = &rest[start..];
        if let Some(literal) = after.strip_prefix("$${") {
            out.push_str("${");
            rest = literal;
        } else if let Some(open) = after.strip_prefix("${") {
            let Some(end) = open.find('}') else {
                errors.push(
                    Diagnostic::new(
                        Code::UnknownVariable,
                        at,
                        format!("'{text}' has a '${{' with no closing '}}'"),
                    )
                    .hint("write ${name}, or $${ for a literal ${"),
                );
                return None;
            };
            let name = &open[..end];
            match lookup(name, errors)? {
                Node::Scalar(value) => out.push_str(value.as_str()),
                _ => {
                    errors.push(
                        Diagnostic::new(Code::UnknownVariable, at, format!("variable '{name}' is a mapping or a list: it cannot be part of the text '{text}'"))
                            .hint(format!("use it as a whole value: `${{{name}}}`")),
                    );
                    return None;
                }
            }
            rest = &open[end + 1..];
        } else {
            out.push('$');
            rest = &after[1..];
        }
    }
    out.push_str(rest);
    let mut spliced = MarkedScalarNode::new(*scalar.span(), out);
    spliced.set_coerce(scalar.may_coerce());
    Some(Node::Scalar(spliced))
}

/// `name` when `text` is exactly `${name}`.
fn whole_reference(text: &str) -> Option<&str> {
    text.strip_prefix("${")
        .and_then(|t| t.strip_suffix('}'))
        .filter(|name| !name.contains(['{', '}', '$']))
}

#[cfg(test)]
mod tests;
