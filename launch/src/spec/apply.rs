//! Puts `--params`/`--set` values into the flow's YAML before it is parsed, so an overridden
//! param goes through every check a written one does.

use std::collections::BTreeMap;

use marked_yaml::{
    types::{MarkedMappingNode, MarkedScalarNode},
    Node, Span,
};

use super::{
    diagnostic::did_you_mean,
    overrides::{Origin, ParamOverride},
    Code, Diagnostic, Loc,
};

/// Where each overridden param came from: operator id → param path (`a.b`) → origin.
pub(crate) type Origins = BTreeMap<String, BTreeMap<String, Origin>>;

/// Applies `overrides` in order; a later one wins over an earlier one and over the file.
pub(crate) fn apply(root: &mut Node, overrides: &[ParamOverride]) -> (Origins, Vec<Diagnostic>) {
    let mut origins = Origins::new();
    let mut errors = Vec::new();
    let Some(operators) = root
        .as_mapping_mut()
        .and_then(|top| top.get_mut(&MarkedScalarNode::from("operators")))
        .and_then(Node::as_mapping_mut)
    else {
        // No `operators:` is reported by the parser; nothing to apply to.
        return (origins, errors);
    };
    let ids: Vec<String> = operators.keys().map(|k| k.as_str().to_owned()).collect();
    for item in overrides {
        let Some((op, path)) = split_key(&item.key, &ids) else {
            let guess = item.key.split('.').next().unwrap_or_default();
            errors.push(
                Diagnostic::new(
                    Code::BadOverride,
                    Loc::default(),
                    format!("the flow has no operator '{guess}'"),
                )
                .at_origin(&item.origin)
                .hint(
                    did_you_mean(guess, ids.iter().map(String::as_str))
                        .unwrap_or_else(|| format!("its operators: {}", ids.join(", "))),
                ),
            );
            continue;
        };
        let Some(operator) = operators
            .get_mut(&MarkedScalarNode::from(op.as_str()))
            .and_then(Node::as_mapping_mut)
        else {
            continue; // an operator that is not a mapping is reported by the parser
        };
        match set_param(operator, &path, item.value.clone()) {
            Ok(()) => {
                origins
                    .entry(op)
                    .or_default()
                    .insert(path.join("."), item.origin.clone());
            }
            Err(message) => errors.push(
                Diagnostic::new(Code::BadOverride, Loc::default(), message).at_origin(&item.origin),
            ),
        }
    }
    (origins, errors)
}

/// `OP.PARAM.FIELD` → (`OP`, [`PARAM`, `FIELD`]), taking the longest operator id that fits
/// (ids may hold dots).
fn split_key(key: &str, ids: &[String]) -> Option<(String, Vec<String>)> {
    ids.iter()
        .filter(|id| {
            key.strip_prefix(id.as_str())
                .is_some_and(|rest| rest.len() > 1 && rest.starts_with('.'))
        })
        .max_by_key(|id| id.len())
        .map(|id| {
            let path = key[id.len() + 1..].split('.').map(str::to_owned).collect();
            (id.clone(), path)
        })
}

fn set_param(operator: &mut MarkedMappingNode, path: &[String], value: Node) -> Result<(), String> {
    let params_key = MarkedScalarNode::from("params");
    let is_unset = operator.get(&params_key).is_none_or(|p| {
        p.as_scalar()
            .is_some_and(|s| s.as_str().is_empty() || s.as_str() == "~" || s.as_str() == "null")
    });
    if is_unset {
        operator.insert(params_key.clone(), empty_mapping());
    }
    let mut map = operator
        .get_mut(&params_key)
        .and_then(Node::as_mapping_mut)
        .ok_or_else(|| "its `params:` in the file is not a mapping".to_owned())?;
    let (last, parents) = path
        .split_last()
        .ok_or_else(|| "no param named".to_owned())?;
    for (depth, field) in parents.iter().enumerate() {
        let key = MarkedScalarNode::from(field.as_str());
        if !map.contains_key(&key) {
            map.insert(key.clone(), empty_mapping());
        }
        map = map
            .get_mut(&key)
            .and_then(Node::as_mapping_mut)
            .ok_or_else(|| {
                format!(
                    "param '{}' is a single value or a list in the flow, so it has no field '{}'",
                    path[..=depth].join("."),
                    path[depth + 1]
                )
            })?;
    }
    map.insert(MarkedScalarNode::from(last.as_str()), value);
    Ok(())
}

fn empty_mapping() -> Node {
    Node::Mapping(MarkedMappingNode::new_empty(Span::new_blank()))
}

#[cfg(test)]
mod tests {
    use super::split_key;

    #[test]
    fn the_longest_operator_id_that_fits_takes_the_key() {
        let ids = vec!["uav1".to_owned(), "uav1.sim".to_owned()];
        let (op, path) = split_key("uav1.sim.seed", &ids).unwrap();
        assert_eq!((op.as_str(), path), ("uav1.sim", vec!["seed".to_owned()]));
        let (op, path) = split_key("uav1.rate_hz", &ids).unwrap();
        assert_eq!((op.as_str(), path), ("uav1", vec!["rate_hz".to_owned()]));
        assert!(split_key("uav2.seed", &ids).is_none());
        assert!(split_key("uav1.", &ids).is_none());
    }
}
