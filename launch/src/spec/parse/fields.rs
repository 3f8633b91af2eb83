//! The parts of an operator: inputs, outputs, restart policy, environment.

use std::collections::BTreeMap;

use marked_yaml::Node;

use super::{
    super::{
        diagnostic::did_you_mean,
        model::*,
        yaml::{loc, node_loc},
        Code, Diagnostic,
    },
    is_null, self_string, Parser, INPUT_KEYS, RESTART_KEYS,
};
use hitl_sdk::{keys::is_valid_name, InputMode};

use crate::spec::{Loc, ALL_OUTPUTS};

impl Parser {
    pub(super) fn inputs(&mut self, node: &Node, what: &str) -> Vec<InputSpec> {
        let Some(map) = self.mapping(node, &format!("`inputs:` of {what}")) else {
            return Vec::new();
        };
        let mut inputs = Vec::new();
        for (key, value) in map.iter() {
            let name = key.as_str().to_owned();
            self.check_name(&name, loc(key.span()), "input name");
            let mut input = InputSpec {
                name,
                loc: node_loc(value),
                from_operator: String::new(),
                from_output: String::new(),
                mode: None,
                queue: None,
                r#type: None,
            };
            let source = match value {
                Node::Mapping(fields) => {
                    self.check_keys(fields, INPUT_KEYS, &format!("input '{}'", input.name));
                    input.mode = fields.get_node("mode").and_then(|n| self.mode(n));
                    input.queue = fields
                        .get_node("queue")
                        .and_then(|n| self.unsigned(n, "`queue:`"))
                        .and_then(|q| usize::try_from(q).ok());
                    input.r#type = fields
                        .get_node("type")
                        .and_then(|n| self.string(n, "`type:`"));
                    match fields.get_node("from") {
                        Some(from) => {
                            input.loc = node_loc(from);
                            self.string(from, "`from:`")
                        }
                        None => {
                            self.error(Diagnostic::new(
                                Code::InvalidValue,
                                node_loc(value),
                                format!("input '{}' has no `from:`", input.name),
                            ));
                            None
                        }
                    }
                }
                other => self.string(other, &format!("input '{}'", input.name)),
            };
            let Some(source) = source else { continue };
            if source == ALL_OUTPUTS {
                // Expanded into one input per output once every operator is known
                // (`spec::expand_all_outputs`).
                input.from_operator = ALL_OUTPUTS.into();
                input.from_output = ALL_OUTPUTS.into();
                inputs.push(input);
                continue;
            }
            match source.split_once('/') {
                Some((op, out)) if is_valid_name(op) && is_valid_name(out) => {
                    input.from_operator = op.into();
                    input.from_output = out.into();
                    inputs.push(input);
                }
                _ => self.error(
                    Diagnostic::new(
                        Code::InvalidValue,
                        input.loc,
                        format!(
                            "input '{}' must name `operator/output`, not '{source}'",
                            input.name
                        ),
                    )
                    .hint(
                        "for example `image: camera/image`, or \"**\" for every output of the flow",
                    ),
                ),
            }
        }
        inputs
    }

    pub(super) fn outputs(&mut self, node: &Node, what: &str) -> Vec<OutputDecl> {
        let declare = |parser: &mut Self, name: &str, at: Loc, ty: Option<String>| {
            parser.check_name(name, at, "output name");
            OutputDecl {
                name: name.into(),
                r#type: ty,
                loc: at,
            }
        };
        match node {
            Node::Sequence(items) => items
                .iter()
                .filter_map(|item| Some(declare(self, &self_string(item)?, node_loc(item), None)))
                .collect(),
            Node::Mapping(map) => map
                .iter()
                .map(|(key, value)| {
                    let ty = if is_null(value) {
                        None
                    } else {
                        self.string(value, "output type")
                    };
                    declare(self, key.as_str(), loc(key.span()), ty)
                })
                .collect(),
            Node::Scalar(_) => {
                self.error(Diagnostic::new(
                    Code::InvalidValue,
                    node_loc(node),
                    format!("`outputs:` of {what} must be a list of names or a mapping name: Type"),
                ));
                Vec::new()
            }
        }
    }

    pub(super) fn restart(&mut self, node: &Node) -> Restart {
        let mut restart = Restart::default();
        match node {
            Node::Mapping(fields) => {
                self.check_keys(fields, RESTART_KEYS, "`restart:`");
                if let Some(policy) = fields.get_node("policy").and_then(|n| self.policy(n)) {
                    restart.policy = policy;
                }
                if let Some(max) = fields
                    .get_node("max_restarts")
                    .and_then(|n| self.unsigned(n, "`max_restarts:`"))
                {
                    restart.max_restarts = u32::try_from(max).unwrap_or(u32::MAX);
                }
                if let Some(backoff) = fields
                    .get_node("backoff_ms")
                    .and_then(|n| self.unsigned(n, "`backoff_ms:`"))
                {
                    restart.backoff_ms = backoff;
                }
            }
            other => {
                if let Some(policy) = self.policy(other) {
                    restart.policy = policy;
                }
            }
        }
        restart
    }

    pub(super) fn policy(&mut self, node: &Node) -> Option<RestartPolicy> {
        match self.string(node, "restart policy")?.as_str() {
            "never" => Some(RestartPolicy::Never),
            "on-failure" => Some(RestartPolicy::OnFailure),
            "always" => Some(RestartPolicy::Always),
            other => {
                self.error(
                    Diagnostic::new(
                        Code::InvalidValue,
                        node_loc(node),
                        format!("unknown restart policy '{other}'"),
                    )
                    .hint(
                        did_you_mean(other, ["never", "on-failure", "always"])
                            .unwrap_or_else(|| "use never, on-failure or always".into()),
                    ),
                );
                None
            }
        }
    }

    pub(super) fn mode(&mut self, node: &Node) -> Option<InputMode> {
        match self.string(node, "`mode:`")?.as_str() {
            "latest" => Some(InputMode::Latest),
            "every" => Some(InputMode::Every),
            other => {
                self.error(
                    Diagnostic::new(
                        Code::InvalidValue,
                        node_loc(node),
                        format!("unknown input mode '{other}'"),
                    )
                    .hint("use `latest` (newest message only) or `every` (queue every message)"),
                );
                None
            }
        }
    }

    pub(super) fn env(&mut self, node: &Node) -> BTreeMap<String, String> {
        let Some(map) = self.mapping(node, "`env:`") else {
            return BTreeMap::new();
        };
        map.iter()
            .filter_map(|(k, v)| {
                Some((k.as_str().to_owned(), self.string(v, "environment value")?))
            })
            .collect()
    }
}
