//! Marked YAML nodes → JSON values, remembering where each value stood.

use std::collections::BTreeMap;

use marked_yaml::{types::MarkedScalarNode, Node, Span};
use serde_json::{Number, Value};

use crate::spec::Loc;

pub(crate) fn loc(span: &Span) -> Loc {
    span.start().map_or(Loc::default(), |m| Loc {
        line: m.line(),
        column: m.column(),
    })
}

pub(crate) fn node_loc(node: &Node) -> Loc {
    loc(node.span())
}

/// What kind of YAML value a node is, for "expected a mapping, found a list" messages.
pub(crate) fn describe(node: &Node) -> &'static str {
    match node {
        Node::Scalar(_) => "a single value",
        Node::Mapping(_) => "a mapping",
        Node::Sequence(_) => "a list",
    }
}

/// A scalar with YAML 1.2 core-schema typing (quoted scalars stay strings).
pub(crate) fn scalar_to_json(scalar: &MarkedScalarNode) -> Value {
    let text = scalar.as_str();
    if !scalar.may_coerce() {
        return Value::String(text.into());
    }
    match text {
        "" | "~" | "null" | "Null" | "NULL" => return Value::Null,
        _ => {}
    }
    if let Some(b) = scalar.as_bool() {
        return Value::Bool(b);
    }
    if let Ok(i) = text.parse::<i64>() {
        return Value::Number(i.into());
    }
    if let Ok(u) = text.parse::<u64>() {
        return Value::Number(u.into());
    }
    if text
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_digit() || c == '-' || c == '+' || c == '.')
    {
        if let Some(n) = text.parse::<f64>().ok().and_then(Number::from_f64) {
            return Value::Number(n);
        }
    }
    Value::String(text.into())
}

/// Converts a node to JSON, recording the position of every value under its path
/// (`a.b`, `list[0]`; the root is `""`).
pub(crate) fn to_json(node: &Node, path: &str, locs: &mut BTreeMap<String, Loc>) -> Value {
    locs.insert(path.into(), node_loc(node));
    match node {
        Node::Scalar(scalar) => scalar_to_json(scalar),
        Node::Sequence(items) => Value::Array(
            items
                .iter()
                .enumerate()
                .map(|(i, item)| to_json(item, &format!("{path}[{i}]"), locs))
                .collect(),
        ),
        Node::Mapping(map) => Value::Object(
            map.iter()
                .map(|(key, value)| {
                    let child = if path.is_empty() {
                        key.as_str().to_owned()
                    } else {
                        format!("{path}.{}", key.as_str())
                    };
                    locs.insert(format!("{child}#key"), loc(key.span()));
                    (key.as_str().to_owned(), to_json(value, &child, locs))
                })
                .collect(),
        ),
    }
}
