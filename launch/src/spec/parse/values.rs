//! Value helpers: each reports a DF010 (or DF005 for unknown keys) and returns `None` on a
//! mismatch, so parsing goes on and every mistake is reported.

use marked_yaml::{types::MarkedMappingNode, Node};

use super::{
    super::{
        diagnostic::did_you_mean,
        yaml::{describe, loc, node_loc, scalar_to_json},
        Code, Diagnostic,
    },
    Parser,
};

use hitl_sdk::keys::is_valid_name;

use crate::spec::Loc;

impl Parser {
    pub(super) fn mapping<'n>(
        &mut self,
        node: &'n Node,
        what: &str,
    ) -> Option<&'n MarkedMappingNode> {
        let map = node.as_mapping();
        if map.is_none() {
            self.error(Diagnostic::new(
                Code::InvalidValue,
                node_loc(node),
                format!("{what} must be a mapping, found {}", describe(node)),
            ));
        }
        map
    }

    pub(super) fn string(&mut self, node: &Node, what: &str) -> Option<String> {
        let value = self_string(node);
        if value.is_none() {
            self.error(Diagnostic::new(
                Code::InvalidValue,
                node_loc(node),
                format!("{what} must be a single value, found {}", describe(node)),
            ));
        }
        value
    }

    pub(super) fn boolean(&mut self, node: &Node, what: &str) -> bool {
        match node.as_scalar().and_then(|s| s.as_bool()) {
            Some(b) => b,
            None => {
                self.error(Diagnostic::new(
                    Code::InvalidValue,
                    node_loc(node),
                    format!("{what} must be true or false"),
                ));
                false
            }
        }
    }

    pub(super) fn unsigned(&mut self, node: &Node, what: &str) -> Option<u64> {
        let value = node
            .as_scalar()
            .map(scalar_to_json)
            .and_then(|v| v.as_u64());
        if value.is_none() {
            self.error(Diagnostic::new(
                Code::InvalidValue,
                node_loc(node),
                format!("{what} must be a whole number ≥ 0"),
            ));
        }
        value
    }

    pub(super) fn name(&mut self, node: &Node, what: &str) -> Option<String> {
        let name = self.string(node, what)?;
        self.check_name(&name, node_loc(node), what);
        Some(name)
    }

    pub(super) fn check_name(&mut self, name: &str, at: Loc, what: &str) {
        if !is_valid_name(name) {
            self.error(Diagnostic::new(Code::InvalidValue, at, format!("{what} '{name}' is not a valid name"))
                .hint("use letters, digits, '_', '-' and '.'; no '/', '*', '$' or leading '@' (it becomes part of a Zenoh key)"));
        }
    }

    pub(super) fn check_keys(&mut self, map: &MarkedMappingNode, allowed: &[&str], what: &str) {
        for (key, _) in map.iter() {
            if !allowed.contains(&key.as_str()) {
                let hint = did_you_mean(key.as_str(), allowed.iter().copied())
                    .unwrap_or_else(|| format!("allowed here: {}", allowed.join(", ")));
                self.error(
                    Diagnostic::new(
                        Code::UnknownField,
                        loc(key.span()),
                        format!("unknown field '{}' in {what}", key.as_str()),
                    )
                    .hint(hint),
                );
            }
        }
    }
}

pub(super) fn self_string(node: &Node) -> Option<String> {
    node.as_scalar().map(|s| s.as_str().to_owned())
}

pub(super) fn is_null(node: &Node) -> bool {
    node.as_scalar()
        .is_some_and(|s| scalar_to_json(s).is_null())
}
