//! Whether the parts of a parsed [`Dataflow`] fit together: kinds exist, machines exist, every
//! input names an existing output of a matching type, params fit their kind, programs exist, and
//! only an arbiter commands a vehicle.

use std::path::{Path, PathBuf};

use hitl_schemas::Message;

use super::{diagnostic::did_you_mean, model::*, Code, Diagnostic};
use hitl_sdk::{BuiltinKind, PortSpec};

pub(crate) fn validate(dataflow: &Dataflow, kinds: &[BuiltinKind]) -> Vec<Diagnostic> {
    let mut errors = Vec::new();
    for machine in &dataflow.machines {
        if let Some(agent) = machine
            .agent
            .as_deref()
            .filter(|a| !hitl_sdk::keys::is_valid_name(a))
        {
            // The agent is found by name on the network: the name is a key chunk.
            errors.push(
                Diagnostic::new(
                    Code::BadAgentName,
                    machine.loc,
                    format!("machine '{}': agent name '{agent}' cannot be found on the network", machine.name),
                )
                .hint("an agent's name is one key chunk: letters, digits, '_', '-' and '.', not starting with '@' (as `hitl-flow agent --name` takes it)"),
            );
        }
    }
    let kind_of = |op: &OperatorSpec| kind_of(kinds, op);
    for op in &dataflow.operators {
        match &op.exec {
            Exec::Builtin(kind) => match kind_of(op) {
                Some(builtin) => check_builtin(op, builtin, &dataflow.base_dir(), &mut errors),
                None => errors.push(
                    Diagnostic::new(
                        Code::UnknownKind,
                        op.exec_loc,
                        format!("operator '{}' has unknown kind '{kind}'", op.id),
                    )
                    .hint(optional_kind_hint(kind).unwrap_or_else(|| {
                        did_you_mean(kind, kinds.iter().map(|k| k.kind)).unwrap_or_else(|| {
                            format!(
                                "built-in kinds: {} (or use `run:` for your own program)",
                                kinds.iter().map(|k| k.kind).collect::<Vec<_>>().join(", ")
                            )
                        })
                    })),
                ),
            },
            Exec::Run(command) => check_program(dataflow, op, command, &mut errors),
        }
        if op.critical && op.restart.policy != RestartPolicy::Never {
            errors.push(Diagnostic::new(Code::InvalidValue, op.loc, format!("operator '{}' is critical and has a restart policy", op.id))
                .hint("a critical operator is never restarted — its end stops the flow safely; drop `restart:` or `critical:`"));
        }
        for decl in &op.outputs {
            check_type_name(decl.r#type.as_deref(), decl.loc, &mut errors);
        }
        if let Some((machine, at)) = &op.machine {
            if !dataflow.machines.iter().any(|m| &m.name == machine) {
                let known: Vec<&str> = dataflow.machines.iter().map(|m| m.name.as_str()).collect();
                errors.push(
                    Diagnostic::new(
                        Code::UnknownMachine,
                        *at,
                        format!(
                            "operator '{}' is placed on unknown machine '{machine}'",
                            op.id
                        ),
                    )
                    .hint(
                        did_you_mean(machine, known.iter().copied()).unwrap_or_else(|| {
                            if known.is_empty() {
                                "declare it under a top-level `machines:`".into()
                            } else {
                                format!("machines: {}", known.join(", "))
                            }
                        }),
                    ),
                );
            }
        }
        for input in &op.inputs {
            check_type_name(input.r#type.as_deref(), input.loc, &mut errors);
            check_source(dataflow, op, input, kinds, &mut errors);
        }
    }
    super::clock::check(dataflow, kinds, &mut errors);
    errors
}

/// The built-in kind an operator runs, if it names a known one.
pub(crate) fn kind_of<'k>(kinds: &'k [BuiltinKind], op: &OperatorSpec) -> Option<&'k BuiltinKind> {
    match &op.exec {
        Exec::Builtin(kind) => kinds.iter().find(|k| k.kind == kind),
        Exec::Run(_) => None,
    }
}

/// Every output of an operator with its type where known — a kind's own, then what the YAML's
/// `outputs:` declares for a `run:` operator or an [`hitl_sdk::Operator::ANY_OUTPUTS`] kind.
/// `None` for an unknown kind. The one answer `"**"`, the checks and the plan all use.
pub(crate) fn outputs_of(
    kinds: &[BuiltinKind],
    op: &OperatorSpec,
) -> Option<Vec<(String, Option<String>)>> {
    let declared = || {
        op.outputs
            .iter()
            .map(|d| (d.name.clone(), d.r#type.clone()))
    };
    let Some(kind) = kind_of(kinds, op) else {
        return match op.exec {
            Exec::Builtin(_) => None,
            Exec::Run(_) => Some(declared().collect()),
        };
    };
    let mut outputs: Vec<(String, Option<String>)> = (kind.outputs)()
        .iter()
        .map(|p| (p.name.to_owned(), Some(p.type_name.to_owned())))
        .collect();
    if kind.any_outputs {
        for (name, ty) in declared() {
            if !outputs.iter().any(|(own, _)| own == &name) {
                outputs.push((name, ty));
            }
        }
    }
    Some(outputs)
}

fn check_builtin(op: &OperatorSpec, kind: &BuiltinKind, base: &Path, errors: &mut Vec<Diagnostic>) {
    if kind.any_outputs {
        check_declared_outputs(op, kind, base, errors);
    } else if let Some(decl) = op.outputs.first() {
        errors.push(
            Diagnostic::new(
                Code::UnknownField,
                decl.loc,
                format!("operator '{}': `outputs:` is for `run:` operators", op.id),
            )
            .hint(format!(
                "kind '{}' has fixed outputs: {}",
                kind.kind,
                PortSpec::describe(&(kind.outputs)())
            )),
        );
    }
    let ports = (kind.inputs)();
    for input in &op.inputs {
        if !kind.any_inputs && !ports.iter().any(|p| p.name == input.name) {
            errors.push(
                Diagnostic::new(
                    Code::UnknownInput,
                    input.loc,
                    format!(
                        "kind '{}' has no input '{}' (operator '{}')",
                        kind.kind, input.name, op.id
                    ),
                )
                .hint(
                    did_you_mean(&input.name, ports.iter().map(|p| p.name))
                        .unwrap_or_else(|| format!("its inputs: {}", PortSpec::describe(&ports))),
                ),
            );
        }
    }
    for port in ports.iter().filter(|p| p.required) {
        if !op.inputs.iter().any(|i| i.name == port.name) {
            errors.push(
                Diagnostic::new(
                    Code::MissingInput,
                    op.loc,
                    format!(
                        "operator '{}' (kind '{}') needs input '{}' ({})",
                        op.id, kind.kind, port.name, port.type_name
                    ),
                )
                .hint(format!(
                    "add `inputs: {{ {}: OPERATOR/OUTPUT }}`",
                    port.name
                )),
            );
        }
    }
    if let Err(error) = (kind.check_params)(&op.params, base) {
        let general = format!(
            "`hitl-flow op --list` shows the params of every kind; see docs/operators.md#{}",
            kind.kind
        );
        errors.push(
            param_diagnostic(
                op,
                error.path(),
                format!("operator '{}' (kind '{}'): {error}", op.id, kind.kind),
            )
            .hint(unknown_param_guess(&error).unwrap_or(general)),
        );
    }
}

/// An [`hitl_sdk::Operator::ANY_OUTPUTS`] kind publishes what its outputs declare: each needs a
/// type, and the operator must be able to publish it ([`BuiltinKind::check_outputs`]).
fn check_declared_outputs(
    op: &OperatorSpec,
    kind: &BuiltinKind,
    base: &Path,
    errors: &mut Vec<Diagnostic>,
) {
    let mut typed = Vec::new();
    for decl in &op.outputs {
        match &decl.r#type {
            Some(ty) => typed.push((decl.name.clone(), ty.clone())),
            None => errors.push(
                Diagnostic::new(
                    Code::UnknownType,
                    decl.loc,
                    format!(
                        "output '{}' of operator '{}' (kind '{}') has no message type",
                        decl.name, op.id, kind.kind
                    ),
                )
                .hint(format!(
                    "a {} publishes what its outputs declare: give each its type, e.g. `outputs: {{ {}: Image }}`",
                    kind.kind, decl.name
                )),
            ),
        }
    }
    let known = |ty: &str| hitl_schemas::registry::lookup(ty).is_some();
    // Untyped or unknown types are reported already; params that do not parse will be too.
    if typed.len() != op.outputs.len()
        || !typed.iter().all(|(_, ty)| known(ty))
        || (kind.check_params)(&op.params, base).is_err()
    {
        return;
    }
    if let Err(error) = (kind.check_outputs)(&op.params, base, &op.id, &typed) {
        let at = match &error {
            hitl_sdk::OutputsError::Output { output, .. } => op
                .outputs
                .iter()
                .find(|d| &d.name == output)
                .map_or(op.loc, |d| d.loc),
            hitl_sdk::OutputsError::Params(e) => {
                errors.push(
                    param_diagnostic(
                        op,
                        e.path(),
                        format!("operator '{}' (kind '{}'): {error}", op.id, kind.kind),
                    )
                    .hint(format!("see docs/operators.md#{}", kind.kind)),
                );
                return;
            }
        };
        errors.push(
            Diagnostic::new(
                Code::InvalidParams,
                at,
                format!("operator '{}' (kind '{}'): {error}", op.id, kind.kind),
            )
            .hint(format!("see docs/operators.md#{}", kind.kind)),
        );
    }
}

/// A DF007 about param `path`: at the override that set it (or one of its fields or parents), or
/// where the file writes it.
pub(crate) fn param_diagnostic(op: &OperatorSpec, path: &str, message: String) -> Diagnostic {
    let covers = |set: &str| {
        set == path
            || path
                .strip_prefix(set)
                .is_some_and(|rest| rest.starts_with(['.', '[']))
            || (!path.is_empty()
                && set
                    .strip_prefix(path)
                    .is_some_and(|rest| rest.starts_with('.')))
    };
    let diagnostic = Diagnostic::new(Code::InvalidParams, param_loc(op, path), message);
    match op.param_origins.iter().find(|(set, _)| covers(set)) {
        Some((_, origin)) => diagnostic.at_origin(origin),
        None => diagnostic,
    }
}

/// "did you mean 'model'?" for a param the kind does not have.
fn unknown_param_guess(error: &hitl_sdk::ParamsError) -> Option<String> {
    let (path, known): (&str, Vec<&str>) = match error {
        hitl_sdk::ParamsError::Unknown { path, known } => {
            (path, known.split(", ").map(str::trim).collect())
        }
        // serde's own words: "unknown field `modle`, expected one of `model`, `watch`".
        hitl_sdk::ParamsError::Invalid { path, message }
            if message.starts_with("unknown field") =>
        {
            let expected = message.split_once("expected").map_or("", |(_, rest)| rest);
            (path, expected.split('`').skip(1).step_by(2).collect())
        }
        hitl_sdk::ParamsError::Invalid { .. } => return None,
    };
    let wrong = path.rsplit('.').next().unwrap_or(path);
    did_you_mean(wrong, known)
}

/// Where param `path` is written (its key if known), else the `params:` map.
fn param_loc(op: &OperatorSpec, path: &str) -> super::Loc {
    op.param_locs
        .get(&format!("{path}#key"))
        .or_else(|| op.param_locs.get(path))
        .copied()
        .unwrap_or(op.params_loc)
}

fn check_source(
    dataflow: &Dataflow,
    op: &OperatorSpec,
    input: &InputSpec,
    kinds: &[BuiltinKind],
    errors: &mut Vec<Diagnostic>,
) {
    let own_kind = kind_of(kinds, op);
    let source = format!("{}/{}", input.from_operator, input.from_output);
    let Some(producer) = dataflow.operator(&input.from_operator) else {
        let hint = did_you_mean(
            &input.from_operator,
            dataflow.operators.iter().map(|o| o.id.as_str()),
        );
        errors.push(
            Diagnostic::new(
                Code::UnknownSource,
                input.loc,
                format!(
                    "input '{}' of operator '{}' names no operator '{}'",
                    input.name, op.id, input.from_operator
                ),
            )
            .hint_opt(hint),
        );
        return;
    };
    // An unknown kind is reported already.
    let Some(outputs) = outputs_of(kinds, producer) else {
        return;
    };
    let Some((_, produced)) = outputs.iter().find(|(name, _)| name == &input.from_output) else {
        let candidates: Vec<String> = outputs
            .iter()
            .map(|(name, _)| format!("{}/{name}", producer.id))
            .collect();
        let hint =
            did_you_mean(&source, candidates.iter().map(String::as_str)).unwrap_or_else(|| {
                if candidates.is_empty() {
                    format!(
                        "'{}' declares no outputs; add `outputs: [{}]` to it",
                        producer.id, input.from_output
                    )
                } else {
                    format!("outputs of '{}': {}", producer.id, candidates.join(", "))
                }
            });
        errors.push(
            Diagnostic::new(
                Code::UnknownSource,
                input.loc,
                format!(
                    "input '{}' of operator '{}' names no output '{source}'",
                    input.name, op.id
                ),
            )
            .hint(hint),
        );
        return;
    };
    if own_kind.is_some_and(|kind| kind.any_inputs) && produced.is_none() && input.r#type.is_none()
    {
        errors.push(
            Diagnostic::new(
                Code::UnknownType,
                input.loc,
                format!(
                    "input '{}' of operator '{}' takes '{source}', whose message type is not declared",
                    input.name, op.id
                ),
            )
            .hint(format!(
                "a {} decodes what it takes: declare it (`outputs: {{ {}: TYPE }}` on '{}') or give the input a `type:`",
                own_kind.map_or("kind", |k| k.kind),
                input.from_output,
                producer.id
            )),
        );
    }
    let expected = own_kind
        .and_then(|kind| {
            (kind.inputs)()
                .into_iter()
                .find(|p| p.name == input.name)
                .map(|p| p.type_name.to_owned())
        })
        .or_else(|| input.r#type.clone());
    // What the input receives: its declared (or the kind's) type, else what its source produces.
    let received = expected.as_deref().or(produced.as_deref());
    // An any-inputs kind (a recorder) only listens to commands; it drives nothing.
    let listens = own_kind.is_some_and(|kind| kind.any_inputs);
    if received == Some(hitl_schemas::VehicleCommand::TYPE_NAME) && !listens {
        check_command_source(dataflow, op, input, producer, &source, errors);
    }
    if let (Some(produced), Some(expected)) = (produced, expected) {
        if produced != &expected {
            errors.push(Diagnostic::new(Code::TypeMismatch, input.loc, format!("input '{}' of operator '{}' expects {expected}, but '{source}' produces {produced}", input.name, op.id))
                .hint(format!("wire '{}' from an output of type {expected}", input.name)));
        }
    }
}

/// The kind of the one operator allowed to command a vehicle.
const ARBITER_KIND: &str = "arbiter";

fn is_arbiter(op: &OperatorSpec) -> bool {
    matches!(&op.exec, Exec::Builtin(kind) if kind == ARBITER_KIND)
}

/// DESIGN §6: every command that reaches a vehicle went through the arbiter — the deadman, the
/// override, the failsafe and the e-stop live there — so no flow bypasses it by accident. An
/// input that receives `VehicleCommand`s must be fed by an `op: arbiter` operator (the arbiter's
/// own inputs excepted: it is the one that decides).
fn check_command_source(
    dataflow: &Dataflow,
    op: &OperatorSpec,
    input: &InputSpec,
    producer: &OperatorSpec,
    source: &str,
    errors: &mut Vec<Diagnostic>,
) {
    if is_arbiter(producer) || is_arbiter(op) {
        return;
    }
    let hint = match dataflow.operators.iter().find(|o| is_arbiter(o)) {
        Some(arbiter) => format!(
            "wire `{}: {}/command`: only the arbiter may command a vehicle",
            input.name, arbiter.id
        ),
        None => format!(
            "add an arbiter (`arbiter: {{ op: arbiter, ... }}`) and wire `{}: arbiter/command`; \
             only the arbiter may command a vehicle",
            input.name
        ),
    };
    errors.push(
        Diagnostic::new(
            Code::CommandBypassesArbiter,
            input.loc,
            format!(
                "input '{}' of operator '{}' takes vehicle commands from '{source}', which is not an arbiter",
                input.name, op.id
            ),
        )
        .hint(hint),
    );
}

fn check_type_name(name: Option<&str>, at: super::Loc, errors: &mut Vec<Diagnostic>) {
    if let Some(name) = name {
        if hitl_schemas::registry::lookup(name).is_none() {
            let names = hitl_schemas::registry::names();
            errors.push(
                Diagnostic::new(
                    Code::UnknownType,
                    at,
                    format!("unknown message type '{name}'"),
                )
                .hint(
                    did_you_mean(name, names.iter().copied())
                        .unwrap_or_else(|| format!("types: {}", names.join(", "))),
                ),
            );
        }
    }
}

fn check_program(
    dataflow: &Dataflow,
    op: &OperatorSpec,
    command: &[String],
    errors: &mut Vec<Diagnostic>,
) {
    let Some(program) = command.first().filter(|p| !p.is_empty()) else {
        return;
    };
    let base = dataflow.base_dir();
    if resolve_program(&base, program).is_none() {
        errors.push(Diagnostic::new(Code::ExecutableNotFound, op.exec_loc, format!("operator '{}': program '{program}' not found", op.id))
            .hint(if program.contains('/') { format!("paths are relative to the dataflow's directory ({}); is it there and executable?", base.display()) } else { "it is not on PATH; give a path such as ./my_op".into() }));
    }
    // `run: [python3, script.py]`: a missing script is as fatal as a missing program.
    for arg in command.iter().skip(1).filter(|a| is_script(a)) {
        if !base.join(arg).is_file() {
            errors.push(
                Diagnostic::new(
                    Code::ExecutableNotFound,
                    op.exec_loc,
                    format!("operator '{}': script '{arg}' not found", op.id),
                )
                .hint(format!(
                    "paths are relative to the dataflow's directory ({})",
                    base.display()
                )),
            );
        }
    }
}

fn is_script(arg: &str) -> bool {
    [".py", ".sh", ".js", ".rb"]
        .iter()
        .any(|ext| arg.ends_with(ext))
        && !arg.starts_with('-')
}

/// Where `program` would be found: relative to `base` if it has a `/`, else on PATH.
pub(crate) fn resolve_program(base: &Path, program: &str) -> Option<PathBuf> {
    use std::os::unix::fs::PermissionsExt;
    let executable = |p: &Path| {
        p.metadata()
            .is_ok_and(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
    };
    if program.contains('/') {
        let path = base.join(program);
        return executable(&path).then_some(path);
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(program))
            .find(|p| executable(p))
    })
}

/// Kinds `hitl-flow` has only when built with a cargo feature of the same name (device
/// drivers that link system libraries), with the page that says how.
const OPTIONAL_KINDS: &[(&str, &str)] = &[
    ("camera", "docs/devices/camera.md"),
    ("mavlink", "docs/devices/mavlink.md"),
];

/// For a kind this build left out: how to build it in.
fn optional_kind_hint(kind: &str) -> Option<String> {
    let (name, doc) = OPTIONAL_KINDS.iter().find(|(name, _)| *name == kind)?;
    Some(format!(
        "this hitl-flow was built without the `{name}` kind: `cargo build --release -p hitl-flow --features {name}` ({doc})"
    ))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use std::path::Path;

    use hitl_schemas::{PolicyAction, VehicleCommand};

    use hitl_sdk::{BuiltinKind, Node, NodeError, Operator, ParamsError, PortSpec};

    use crate::spec::{load_str, Code, Loc};

    #[derive(serde::Deserialize, schemars::JsonSchema)]
    #[serde(deny_unknown_fields)]
    struct NoParams {}

    /// A built-in kind with the given ports; never run.
    macro_rules! kind {
        ($name:ident, $kind:literal, inputs: $inputs:expr, outputs: $outputs:expr) => {
            struct $name;
            impl Operator for $name {
                const KIND: &'static str = $kind;
                const SUMMARY: &'static str = "test kind";
                type Params = NoParams;
                type Config = NoParams;
                fn inputs() -> Vec<PortSpec> {
                    $inputs
                }
                fn outputs() -> Vec<PortSpec> {
                    $outputs
                }
                fn configure(params: NoParams, _: &Path) -> Result<NoParams, ParamsError> {
                    Ok(params)
                }
                fn run(_: Node, _: NoParams) -> Result<(), NodeError> {
                    Ok(())
                }
            }
        };
    }

    kind!(Vehicle, "vehicle", inputs: vec![PortSpec::of::<VehicleCommand>("command")], outputs: vec![]);
    kind!(Pilot, "pilot", inputs: vec![], outputs: vec![
        PortSpec::of::<VehicleCommand>("command"),
        PortSpec::of::<PolicyAction>("action"),
    ]);
    kind!(Arbiter, "arbiter",
        inputs: vec![PortSpec::of::<PolicyAction>("policy"), PortSpec::of::<VehicleCommand>("fallback").optional()],
        outputs: vec![PortSpec::of::<VehicleCommand>("command")]);

    struct Recorder;
    impl Operator for Recorder {
        const KIND: &'static str = "recorder";
        const SUMMARY: &'static str = "test kind";
        const ANY_INPUTS: bool = true;
        type Params = NoParams;
        type Config = NoParams;
        fn inputs() -> Vec<PortSpec> {
            vec![]
        }
        fn outputs() -> Vec<PortSpec> {
            vec![PortSpec::of::<PolicyAction>("saved")]
        }
        fn configure(params: NoParams, _: &Path) -> Result<NoParams, ParamsError> {
            Ok(params)
        }
        fn run(_: Node, _: NoParams) -> Result<(), NodeError> {
            Ok(())
        }
    }

    /// Publishes what its YAML declares, but never `Pose`.
    struct Player;
    impl Operator for Player {
        const KIND: &'static str = "player";
        const SUMMARY: &'static str = "test kind";
        const ANY_OUTPUTS: bool = true;
        type Params = NoParams;
        type Config = NoParams;
        fn inputs() -> Vec<PortSpec> {
            vec![]
        }
        fn outputs() -> Vec<PortSpec> {
            vec![]
        }
        fn configure(params: NoParams, _: &Path) -> Result<NoParams, ParamsError> {
            Ok(params)
        }
        fn run(_: Node, _: NoParams) -> Result<(), NodeError> {
            Ok(())
        }
        fn check_outputs(
            _: &NoParams,
            _: &str,
            outputs: &[(String, String)],
        ) -> Result<(), hitl_sdk::OutputsError> {
            match outputs.iter().find(|(_, ty)| ty == "Pose") {
                Some((name, _)) => Err(hitl_sdk::OutputsError::Output {
                    output: name.clone(),
                    message: "no poses here".into(),
                }),
                None => Ok(()),
            }
        }
    }

    fn kinds() -> Vec<BuiltinKind> {
        vec![
            hitl_sdk::builtin::<Vehicle>(),
            hitl_sdk::builtin::<Pilot>(),
            hitl_sdk::builtin::<Arbiter>(),
            hitl_sdk::builtin::<Recorder>(),
            hitl_sdk::builtin::<Player>(),
        ]
    }

    #[test]
    fn an_any_outputs_kind_publishes_its_declared_outputs_each_typed() {
        let yaml = "\
name: t
operators:
  play: { op: player, outputs: { command: VehicleCommand, action: PolicyAction } }
  arbiter: { op: arbiter, inputs: { policy: play/action } }
  rec: { op: recorder, inputs: { all: \"**\" } }
";
        let dataflow = load_str(Path::new("t.yaml"), yaml, &kinds()).unwrap();
        let rec = dataflow.operator("rec").unwrap();
        let mut wired: Vec<&str> = rec.inputs.iter().map(|i| i.name.as_str()).collect();
        wired.sort();
        assert_eq!(wired, ["arbiter/command", "play/action", "play/command"]);
        let plan = crate::spec::plan(&dataflow, &kinds(), Path::new("x"), &serde_json::json!({}));
        let play = plan.iter().find(|p| p.id == "play").unwrap();
        assert_eq!(
            play.wiring.outputs["action"].r#type.as_deref(),
            Some("PolicyAction")
        );
        // An untyped declaration, and one the operator refuses, each pointed at.
        let untyped = "\
name: t
operators:
  play:
    op: player
    outputs: [image]
";
        assert_eq!(errors(untyped), [(Code::UnknownType, 5)]);
        let refused = "\
name: t
operators:
  play:
    op: player
    outputs:
      tick: Tick
      pose: Pose
";
        assert_eq!(errors(refused), [(Code::InvalidParams, 7)]);
        // A fixed kind still refuses `outputs:`.
        let fixed = "\
name: t
operators:
  pilot: { op: pilot, outputs: { x: Tick } }
";
        assert_eq!(errors(fixed), [(Code::UnknownField, 3)]);
    }

    #[test]
    fn all_outputs_expands_to_every_other_operators_outputs_each_typed() {
        let yaml = "\
name: t
operators:
  pilot: { op: pilot }
  logger: { run: [sh, -c, 'true'], outputs: { line: Tick } }
  rec: { op: recorder, inputs: { all: \"**\", mine: pilot/action } }
";
        let dataflow = load_str(Path::new("t.yaml"), yaml, &kinds()).unwrap();
        let rec = dataflow.operator("rec").unwrap();
        let mut wired: Vec<(&str, &str)> = rec
            .inputs
            .iter()
            .map(|i| (i.name.as_str(), i.from_output.as_str()))
            .collect();
        wired.sort();
        // Its own `saved` is not among them; an explicit input keeps its name.
        assert_eq!(
            wired,
            [
                ("logger/line", "line"),
                ("mine", "action"),
                ("pilot/command", "command")
            ]
        );
    }

    #[test]
    fn an_any_inputs_kind_refuses_an_input_of_unknown_type() {
        let yaml = "\
name: t
operators:
  logger: { run: [sh, -c, 'true'], outputs: [line] }
  rec: { op: recorder, inputs: { all: \"**\" } }
";
        assert_eq!(errors(yaml), [(Code::UnknownType, 4)]);
        let typed = "\
name: t
operators:
  logger: { run: [sh, -c, 'true'], outputs: [line] }
  rec: { op: recorder, inputs: { line: { from: logger/line, type: Tick } } }
";
        assert_eq!(errors(typed), []);
    }

    /// The (code, line) of every error in `yaml`.
    fn errors(yaml: &str) -> Vec<(Code, usize)> {
        match load_str(Path::new("test.yaml"), yaml, &kinds()) {
            Ok(_) => vec![],
            Err(diagnostics) => diagnostics
                .errors
                .iter()
                .map(|d| (d.code, d.loc.line))
                .collect(),
        }
    }

    const BYPASS: Code = Code::CommandBypassesArbiter;

    #[test]
    fn only_an_arbiter_may_feed_a_vehicle_command_input() {
        let direct = "\
name: t
operators:
  pilot: { op: pilot }
  vehicle: { op: vehicle, inputs: { command: pilot/command } }
";
        assert_eq!(errors(direct), [(BYPASS, 4)]);
        let through_the_arbiter = "\
name: t
operators:
  pilot: { op: pilot }
  arbiter: { op: arbiter, inputs: { policy: pilot/action } }
  vehicle: { op: vehicle, inputs: { command: arbiter/command } }
";
        assert_eq!(errors(through_the_arbiter), []);
    }

    #[test]
    fn the_hint_names_the_flows_arbiter() {
        let yaml = "\
name: t
operators:
  pilot: { op: pilot }
  safety: { op: arbiter, inputs: { policy: pilot/action } }
  vehicle: { op: vehicle, inputs: { command: pilot/command } }
";
        let diagnostics = load_str(Path::new("t.yaml"), yaml, &kinds()).unwrap_err();
        let error = &diagnostics.errors[0];
        assert_eq!(
            (error.code, error.loc),
            (
                BYPASS,
                Loc {
                    line: 5,
                    column: 46
                }
            )
        );
        assert_eq!(
            error.hint.as_deref(),
            Some("wire `command: safety/command`: only the arbiter may command a vehicle")
        );
        assert!(
            diagnostics.to_string().contains("error[DF014]"),
            "{diagnostics}"
        );
    }

    #[test]
    fn run_operators_are_held_to_the_rule_when_their_input_receives_commands() {
        // Declared type, from a `run:` producer.
        let declared = "\
name: t
operators:
  planner: { run: [sh, -c, 'true'], outputs: { cmd: VehicleCommand } }
  driver:
    run: [sh, -c, 'true']
    inputs: { command: { from: planner/cmd, type: VehicleCommand } }
";
        assert_eq!(errors(declared), [(BYPASS, 6)]);
        // No declared type: the source's type is what arrives.
        let inferred = "\
name: t
operators:
  pilot: { op: pilot }
  driver: { run: [sh, -c, 'true'], inputs: { command: pilot/command } }
";
        assert_eq!(errors(inferred), [(BYPASS, 4)]);
        // An untyped `run:` producer feeding a kind's command input.
        let untyped_source = "\
name: t
operators:
  planner: { run: [sh, -c, 'true'], outputs: [cmd] }
  vehicle: { op: vehicle, inputs: { command: planner/cmd } }
";
        assert_eq!(errors(untyped_source), [(BYPASS, 4)]);
        // Neither side typed: nothing is known, nothing is claimed.
        let unknown = "\
name: t
operators:
  planner: { run: [sh, -c, 'true'], outputs: [cmd] }
  driver: { run: [sh, -c, 'true'], inputs: { command: planner/cmd } }
";
        assert_eq!(errors(unknown), []);
        // A `run:` operator named arbiter is not an arbiter.
        let impostor = "\
name: t
operators:
  arbiter: { run: [sh, -c, 'true'], outputs: { command: VehicleCommand } }
  vehicle: { op: vehicle, inputs: { command: arbiter/command } }
";
        assert_eq!(errors(impostor), [(BYPASS, 4)]);
    }

    #[test]
    fn the_arbiter_itself_may_take_commands_and_a_type_mismatch_is_also_reported() {
        let arbiter_input = "\
name: t
operators:
  pilot: { op: pilot }
  arbiter: { op: arbiter, inputs: { policy: pilot/action, fallback: pilot/command } }
  vehicle: { op: vehicle, inputs: { command: arbiter/command } }
";
        assert_eq!(errors(arbiter_input), []);
        let wrong_type = "\
name: t
operators:
  pilot: { op: pilot }
  vehicle: { op: vehicle, inputs: { command: pilot/action } }
";
        assert_eq!(errors(wrong_type), [(Code::TypeMismatch, 4), (BYPASS, 4)]);
    }

    #[test]
    fn a_kind_left_out_of_the_build_says_how_to_build_it() {
        let hint = super::optional_kind_hint("camera").unwrap();
        assert!(hint.contains("--features camera"), "{hint}");
        assert!(hint.contains("docs/devices/camera.md"), "{hint}");
        assert!(super::optional_kind_hint("camrea").is_none());
    }
}
