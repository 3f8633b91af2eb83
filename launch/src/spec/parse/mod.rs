//! YAML text → [`Dataflow`]: the shape of the file (fields, value kinds). Whether the parts fit
//! together (kinds, wiring, types) is `validate`'s job.

use std::{collections::BTreeMap, path::Path};

use marked_yaml::{LoadError, LoaderOptions, Node};

use super::{
    apply,
    model::*,
    overrides::Overrides,
    vars,
    yaml::{loc, node_loc, to_json},
    Code, Diagnostic, Loc,
};

mod fields;
mod values;

use values::{is_null, self_string};

/// Fields allowed at the top of a dataflow file.
pub const TOP_KEYS: &[&str] = &["name", "vars", "clock", "machines", "operators", "zenoh"];
/// Fields allowed in an operator.
pub const OPERATOR_KEYS: &[&str] = &[
    "op",
    "run",
    "inputs",
    "outputs",
    "params",
    "restart",
    "critical",
    "control_path",
    "check",
    "machine",
    "env",
];
pub(crate) const INPUT_KEYS: &[&str] = &["from", "mode", "queue", "type"];
pub(crate) const RESTART_KEYS: &[&str] = &["policy", "max_restarts", "backoff_ms"];
pub(crate) const MACHINE_KEYS: &[&str] = &["agent"];

pub(crate) fn parse(
    path: &Path,
    text: &str,
    overrides: &Overrides,
) -> (Option<Dataflow>, Vec<Diagnostic>) {
    let options = yaml_options();
    let mut root = match marked_yaml::parse_yaml_with_options(0, text, options) {
        Ok(root) => root,
        Err(error) => return (None, vec![load_error(error)]),
    };
    let mut errors = vars::substitute(&mut root, &overrides.vars);
    let (origins, apply_errors) = apply::apply(&mut root, &overrides.params);
    errors.extend(apply_errors);
    let mut parser = Parser { errors };
    let mut dataflow = parser.dataflow(path, &root);
    if let Some(dataflow) = &mut dataflow {
        for op in &mut dataflow.operators {
            op.param_origins = origins.get(&op.id).cloned().unwrap_or_default();
        }
        dataflow.overrides = overrides.describe();
    }
    (dataflow, parser.errors)
}

/// How every YAML of a flow is read (the file, `--set` values, `--params` files): a key twice is
/// an error, and a quoted scalar stays text (`'7'` is the string "7", as YAML means it).
pub(crate) fn yaml_options() -> LoaderOptions {
    LoaderOptions::default()
        .error_on_duplicate_keys(true)
        .prevent_coercion(true)
}

fn load_error(error: LoadError) -> Diagnostic {
    let at = |m: &marked_yaml::Marker| Loc {
        line: m.line(),
        column: m.column(),
    };
    match error {
        LoadError::DuplicateKey(inner) => {
            let first = loc(inner.prev_key.span());
            Diagnostic::new(
                Code::DuplicateKey,
                loc(inner.key.span()),
                format!("'{}' is defined twice", inner.key.as_str()),
            )
            .hint(format!(
                "the first definition is at line {}; operator ids and fields must be unique",
                first.line
            ))
        }
        LoadError::ScanError(marker, scan) => Diagnostic::new(
            Code::YamlSyntax,
            at(&marker),
            format!("invalid YAML: {scan}"),
        ),
        LoadError::TopLevelMustBeMapping(marker) | LoadError::TopLevelMustBeSequence(marker) => {
            Diagnostic::new(
                Code::InvalidValue,
                at(&marker),
                "a dataflow file must be a mapping with `name:` and `operators:`",
            )
        }
        LoadError::UnexpectedAnchor(marker) => Diagnostic::new(
            Code::YamlSyntax,
            at(&marker),
            "YAML anchors are not supported",
        ),
        LoadError::MappingKeyMustBeScalar(marker) => Diagnostic::new(
            Code::YamlSyntax,
            at(&marker),
            "mapping keys must be plain values",
        ),
        LoadError::UnexpectedTag(marker) => Diagnostic::new(
            Code::YamlSyntax,
            at(&marker),
            "YAML tags (`!tag`) are not supported",
        ),
    }
}

pub(super) struct Parser {
    errors: Vec<Diagnostic>,
}

impl Parser {
    pub(super) fn error(&mut self, diagnostic: Diagnostic) {
        self.errors.push(diagnostic);
    }

    fn dataflow(&mut self, path: &Path, root: &Node) -> Option<Dataflow> {
        let top = self.mapping(root, "the dataflow file")?;
        self.check_keys(top, TOP_KEYS, "the dataflow file");
        let name = match top.get_node("name") {
            Some(node) => self.name(node, "the flow name").unwrap_or_default(),
            None => {
                self.error(
                    Diagnostic::new(
                        Code::InvalidValue,
                        Loc { line: 1, column: 1 },
                        "missing required field 'name'",
                    )
                    .hint(
                        "add `name: my-flow`; the name isolates this flow's keys from other flows",
                    ),
                );
                String::new()
            }
        };
        let machines = top
            .get_node("machines")
            .map(|n| self.machines(n))
            .unwrap_or_default();
        let operators = match top.get_node("operators") {
            Some(node) => self.operators(node),
            None => {
                self.error(Diagnostic::new(
                    Code::InvalidValue,
                    node_loc(root),
                    "missing required field 'operators'",
                ));
                Vec::new()
            }
        };
        let zenoh = top.get_node("zenoh").and_then(|node| {
            self.mapping(node, "`zenoh:`")?;
            Some(to_json(node, "", &mut BTreeMap::new()))
        });
        let clock = top
            .get_node("clock")
            .map(|node| (self.clock(node), node_loc(node)))
            .unwrap_or_default();
        Some(Dataflow {
            clock,
            name,
            path: path.to_path_buf(),
            machines,
            operators,
            zenoh,
            overrides: Vec::new(),
        })
    }

    fn clock(&mut self, node: &Node) -> Clock {
        match self.string(node, "`clock:`").as_deref() {
            Some("wall") | None => Clock::Wall,
            Some("sim") => Clock::Sim,
            Some(other) => {
                self.error(
                    Diagnostic::new(
                        Code::InvalidValue,
                        node_loc(node),
                        format!("`clock: {other}` is no clock"),
                    )
                    .hint("`clock: wall` (the default) or `clock: sim` (the simulator's time, lock-step)"),
                );
                Clock::Wall
            }
        }
    }

    fn machines(&mut self, node: &Node) -> Vec<MachineSpec> {
        let Some(map) = self.mapping(node, "`machines:`") else {
            return Vec::new();
        };
        let mut machines = Vec::new();
        for (key, value) in map.iter() {
            let name = key.as_str().to_owned();
            self.check_name(&name, loc(key.span()), "machine name");
            let mut agent = None;
            if !is_null(value) {
                if let Some(fields) = self.mapping(value, &format!("machine '{name}'")) {
                    self.check_keys(fields, MACHINE_KEYS, &format!("machine '{name}'"));
                    agent = fields
                        .get_node("agent")
                        .and_then(|n| self.string(n, "`agent:`"));
                }
            }
            machines.push(MachineSpec {
                name,
                agent,
                loc: loc(key.span()),
            });
        }
        machines
    }

    fn operators(&mut self, node: &Node) -> Vec<OperatorSpec> {
        let Some(map) = self.mapping(node, "`operators:`") else {
            return Vec::new();
        };
        if map.is_empty() {
            self.error(Diagnostic::new(
                Code::InvalidValue,
                node_loc(node),
                "`operators:` is empty",
            ));
        }
        map.iter()
            .filter_map(|(key, value)| {
                let id = key.as_str().to_owned();
                self.check_name(&id, loc(key.span()), "operator id");
                self.operator(id, loc(key.span()), value)
            })
            .collect()
    }

    fn operator(&mut self, id: String, id_loc: Loc, node: &Node) -> Option<OperatorSpec> {
        let what = format!("operator '{id}'");
        let map = self.mapping(node, &what)?;
        self.check_keys(map, OPERATOR_KEYS, &what);
        let (exec, exec_loc) = match (map.get_node("op"), map.get_node("run")) {
            (Some(op), None) => (
                Exec::Builtin(self.string(op, "`op:`").unwrap_or_default()),
                node_loc(op),
            ),
            (None, Some(run)) => (Exec::Run(self.command(run)), node_loc(run)),
            (Some(op), Some(_)) => {
                self.error(
                    Diagnostic::new(
                        Code::InvalidValue,
                        node_loc(op),
                        format!("{what} has both `op:` and `run:`"),
                    )
                    .hint("use `op:` for a built-in kind or `run:` for an executable, not both"),
                );
                return None;
            }
            (None, None) => {
                self.error(
                    Diagnostic::new(
                        Code::InvalidValue,
                        id_loc,
                        format!("{what} has neither `op:` nor `run:`"),
                    )
                    .hint("add `op: KIND` (see `hitl-flow op --list`) or `run: ./program`"),
                );
                return None;
            }
        };
        let inputs = map
            .get_node("inputs")
            .map(|n| self.inputs(n, &what))
            .unwrap_or_default();
        let outputs = map
            .get_node("outputs")
            .map(|n| self.outputs(n, &what))
            .unwrap_or_default();
        let mut param_locs = BTreeMap::new();
        let (params, params_loc) = match map.get_node("params") {
            Some(node) if !is_null(node) => {
                self.mapping(node, "`params:`");
                (to_json(node, "", &mut param_locs), node_loc(node))
            }
            _ => (serde_json::Value::Object(Default::default()), id_loc),
        };
        let restart = map
            .get_node("restart")
            .map(|n| self.restart(n))
            .unwrap_or_default();
        let critical = map
            .get_node("critical")
            .is_some_and(|n| self.boolean(n, "`critical:`"));
        let control_path = map
            .get_node("control_path")
            .map(|n| self.boolean(n, "`control_path:`"));
        let self_check = match map.get_node("check") {
            Some(node) if matches!(exec, Exec::Builtin(_)) => {
                self.error(
                    Diagnostic::new(
                        Code::InvalidValue,
                        node_loc(node),
                        format!("{what}: `check:` is for `run:` operators"),
                    )
                    .hint(
                        "a built-in kind's params are checked by hitl-flow itself; remove `check:`",
                    ),
                );
                false
            }
            Some(node) => self.boolean(node, "`check:`"),
            None => false,
        };
        let machine = map
            .get_node("machine")
            .and_then(|n| Some((self.string(n, "`machine:`")?, node_loc(n))));
        let env = map.get_node("env").map(|n| self.env(n)).unwrap_or_default();
        Some(OperatorSpec {
            id,
            loc: id_loc,
            exec,
            exec_loc,
            inputs,
            outputs,
            params,
            params_loc,
            param_locs,
            param_origins: BTreeMap::new(),
            restart,
            critical,
            control_path,
            self_check,
            machine,
            env,
        })
    }

    fn command(&mut self, node: &Node) -> Vec<String> {
        let words: Vec<String> = match node {
            Node::Scalar(s) => vec![s.as_str().to_owned()],
            Node::Sequence(items) => items
                .iter()
                .filter_map(|item| self.string(item, "`run:` item"))
                .collect(),
            Node::Mapping(_) => {
                self.error(Diagnostic::new(
                    Code::InvalidValue,
                    node_loc(node),
                    "`run:` must be a program or a list [program, args...]",
                ));
                Vec::new()
            }
        };
        if words.first().is_none_or(String::is_empty) && !matches!(node, Node::Mapping(_)) {
            self.error(Diagnostic::new(
                Code::InvalidValue,
                node_loc(node),
                "`run:` names no program",
            ));
        }
        words
    }
}
