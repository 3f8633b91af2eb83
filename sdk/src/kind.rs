//! Built-in operator kinds: one crate per operator implements [`Operator`]; the CLI lists them
//! (behind cargo features) as [`BuiltinKind`]s, which `check` validates against and
//! `hitl-flow op KIND` runs.

use std::{path::Path, process::ExitCode};

use hitl_schemas::Message;
use serde::de::DeserializeOwned;

use crate::{parse_params, InputMode, Node, NodeError, ParamsError};

/// One input or output of a built-in kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PortSpec {
    pub name: &'static str,
    pub type_name: &'static str,
    /// Default buffering for an input (ignored for outputs).
    pub mode: InputMode,
    /// An input the operator cannot run without (ignored for outputs).
    pub required: bool,
}

impl PortSpec {
    /// An output, or a required input that keeps only the newest message. An operator's own
    /// ports are typed handles whose `spec()` gives this ([`crate::In`], [`crate::Out`]).
    pub fn of<M: Message>(name: &'static str) -> Self {
        PortSpec {
            name,
            type_name: M::TYPE_NAME,
            mode: InputMode::Latest,
            required: true,
        }
    }

    /// Keep every message (queued) instead of the newest only.
    pub fn every(self) -> Self {
        PortSpec {
            mode: InputMode::Every,
            ..self
        }
    }

    /// The operator runs without this input.
    pub fn optional(self) -> Self {
        PortSpec {
            required: false,
            ..self
        }
    }

    /// `image (Image), tick (Tick)`, or `none`: ports as `check` hints and `op --list` show them.
    pub fn describe(ports: &[PortSpec]) -> String {
        if ports.is_empty() {
            return "none".into();
        }
        ports
            .iter()
            .map(|p| format!("{} ({})", p.name, p.type_name))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A built-in operator: a kind name, its ports, its params and config types and its main loop.
///
/// Lifecycle: the launcher starts `hitl-flow op KIND` with the wiring in its environment; the SDK
/// opens the [`Node`], parses [`Operator::Params`] strictly, turns them into the
/// [`Operator::Config`] with [`Operator::configure`] — the very call `hitl-flow check` makes —
/// and hands that to [`Operator::run`], which returns when `node.is_running()` turns false (or
/// the work is done). An `Err` exits non-zero, which the launcher's restart policy sees.
pub trait Operator {
    /// The `op:` value in the YAML.
    const KIND: &'static str;
    /// One line for `hitl-flow op --list` and the docs.
    const SUMMARY: &'static str;
    /// The `params:` as written, deserialised strictly (their JSON Schema is the docs').
    type Params: DeserializeOwned + schemars::JsonSchema;
    /// What [`Operator::run`] receives: the params checked and converted once (durations,
    /// loaded files), so what `hitl-flow check` accepted is exactly what runs. `Self::Params`
    /// itself for an operator with nothing to convert (Rust has no default for an associated
    /// type: such an operator writes `type Config = Params;` and returns `Ok(params)`).
    type Config;
    /// On the path from the human to the vehicle (arbiter, teleop, a scripted human, the
    /// vehicle): `up` runs it with real-time scheduling where the machine allows, so a takeover
    /// is not kept waiting behind rendering and detection on a busy machine. Only light,
    /// never-spinning operators may say so: every thread of the process gets the priority, and
    /// a thread that computes for long must give it up ([`crate::leave_real_time`], as
    /// the sim's renderer does).
    const CONTROL_PATH: bool = false;
    /// Takes inputs of any name and any known type (a recorder): `check` does not hold its
    /// inputs to [`Operator::inputs`], but refuses one whose type nothing declares, since the
    /// operator could not decode it. `"**"` in the YAML wires it to every output of the flow.
    const ANY_INPUTS: bool = false;
    /// Its outputs are what the YAML's `outputs:` declares, each with its type (a player of a
    /// recording publishes whatever it is told to replay), beside [`Operator::outputs`].
    /// `check` then holds the declarations to [`Operator::check_outputs`].
    const ANY_OUTPUTS: bool = false;

    /// How the kind takes part in a `clock: sim` flow (see [`ClockRole`]).
    const CLOCK: ClockRole = ClockRole::WallOnly;

    /// Params that name a file which travels with the operator when it runs on another
    /// machine (a policy's `model`): `up` reads it where the flow file is and sends it to the
    /// agent over Zenoh, so that machine needs no copy. Other files params name resolve there.
    const SHIPPED_FILES: &'static [&'static str] = &[];

    fn inputs() -> Vec<PortSpec>;
    fn outputs() -> Vec<PortSpec>;

    /// Every rule on the params that their type cannot express, and the conversion into what
    /// runs: ranges, consistency, that the files they name exist and make sense. Relative paths
    /// resolve against `base` (the dataflow's directory, where the operator will run; `.` when
    /// it runs). `hitl-flow check` calls it without starting anything, and so does the operator
    /// before [`Operator::run`], which gets the result. What depends on the wiring (an optional
    /// input wired or not) is not known here: `run` decides it.
    fn configure(params: Self::Params, base: &Path) -> Result<Self::Config, ParamsError>;

    fn run(node: Node, config: Self::Config) -> Result<(), NodeError>;

    /// Environment variables the kind's libraries read only from the environment when they
    /// open a device (OpenCV's FFmpeg options for RTSP), from its params. `hitl-flow op` sets
    /// them before the process starts any thread, which is the only time setting one is
    /// sound; one the operator's environment already has (a flow's `env:`) is left as it is.
    fn process_env(_params: &Self::Params) -> Vec<(&'static str, String)> {
        Vec::new()
    }

    /// For an [`Operator::ANY_OUTPUTS`] kind: whether operator `operator` (its id in the flow)
    /// can publish the outputs the YAML declares (name, type), given what
    /// [`Operator::configure`] made. Called by `hitl-flow check` and again when the operator
    /// starts.
    fn check_outputs(
        _config: &Self::Config,
        _operator: &str,
        _outputs: &[(String, String)],
    ) -> Result<(), OutputsError> {
        Ok(())
    }
}

/// How a kind takes part in a `clock: sim` flow, where the simulator's time is every
/// operator's (see `flow_time`). `hitl-flow check` refuses a kind that cannot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ClockRole {
    /// Needs the wall clock — a device, a human at the controls, a recording played at its
    /// pace — so it cannot run in flow time.
    WallOnly,
    /// Runs on flow time: its timers, ages and stamps are the SDK's, which answers the
    /// barrier for it.
    Follows,
    /// Advances flow time (the vehicle simulator): exactly one per `clock: sim` flow.
    Master,
}

/// Why an [`Operator::ANY_OUTPUTS`] kind cannot publish what the YAML declares.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum OutputsError {
    /// The params are at fault (a file they name cannot be read, say).
    #[error(transparent)]
    Params(#[from] ParamsError),
    /// One declared output is at fault.
    #[error("output '{output}': {message}")]
    Output { output: String, message: String },
}

/// [`BuiltinKind::check_outputs`]: params as JSON, the dataflow's directory, the operator's id
/// and its declared outputs (name, type).
pub type CheckOutputs =
    fn(&serde_json::Value, &Path, &str, &[(String, String)]) -> Result<(), OutputsError>;

/// A type-erased [`Operator`], as the CLI's registry holds it.
#[derive(Debug, Clone, Copy)]
pub struct BuiltinKind {
    pub kind: &'static str,
    pub summary: &'static str,
    pub inputs: fn() -> Vec<PortSpec>,
    pub outputs: fn() -> Vec<PortSpec>,
    /// Validates `params:` exactly as the operator will parse them, then
    /// [`Operator::configure`]s them with relative paths resolved against the given directory
    /// (and drops the result).
    pub check_params: fn(&serde_json::Value, &Path) -> Result<(), ParamsError>,
    /// Parses and configures `params:` and runs [`Operator::check_outputs`] on the declared
    /// outputs.
    pub check_outputs: CheckOutputs,
    /// JSON Schema of the params, for docs and editor completion.
    pub params_schema: fn() -> serde_json::Value,
    /// See [`Operator::CONTROL_PATH`].
    pub control_path: bool,
    /// See [`Operator::ANY_INPUTS`].
    pub any_inputs: bool,
    /// See [`Operator::ANY_OUTPUTS`].
    pub any_outputs: bool,
    /// See [`Operator::CLOCK`].
    pub clock: ClockRole,
    /// See [`Operator::SHIPPED_FILES`].
    pub shipped_files: &'static [&'static str],
    /// Runs the operator in this process (the `hitl-flow op KIND` entry point).
    pub main: fn() -> ExitCode,
}

/// Type-erases an [`Operator`].
pub fn builtin<O: Operator>() -> BuiltinKind {
    BuiltinKind {
        kind: O::KIND,
        summary: O::SUMMARY,
        inputs: O::inputs,
        outputs: O::outputs,
        check_params: |value, base| O::configure(parse_params(value)?, base).map(drop),
        check_outputs: |value, base, operator, outputs| {
            let config = O::configure(parse_params(value)?, base)?;
            O::check_outputs(&config, operator, outputs)
        },
        params_schema: || {
            serde_json::to_value(schemars::schema_for!(O::Params)).unwrap_or_default()
        },
        main: run_main::<O>,
        control_path: O::CONTROL_PATH,
        any_inputs: O::ANY_INPUTS,
        any_outputs: O::ANY_OUTPUTS,
        shipped_files: O::SHIPPED_FILES,
        clock: O::CLOCK,
    }
}

/// The outputs the launcher wired, as (name, type); an untyped one (never past `check`) as "".
fn declared_outputs(node: &Node) -> Vec<(String, String)> {
    node.wiring()
        .outputs
        .iter()
        .map(|(name, output)| (name.clone(), output.r#type.clone().unwrap_or_default()))
        .collect()
}

fn run_main<O: Operator>() -> ExitCode {
    crate::init_logging();
    match start::<O>() {
        Ok(()) => ExitCode::SUCCESS,
        Err(error) => {
            tracing::error!("{error}");
            ExitCode::from(error.exit_code())
        }
    }
}

/// Joins the flow and runs the operator; everything that can fail before and during it.
fn start<O: Operator>() -> Result<(), NodeError> {
    let wiring = crate::wiring::Wiring::from_env()?;
    let params = parse_params::<O::Params>(&wiring.params)?;
    // Still one thread: the node (signals, Zenoh) starts below.
    for (name, value) in O::process_env(&params) {
        match std::env::var(name) {
            Ok(set) => tracing::info!("{name} is set ({set:?}); the params do not change it"),
            Err(_) => std::env::set_var(name, value),
        }
    }
    let node = Node::from_wiring(wiring)?;
    // The very call `hitl-flow check` made, so the two cannot disagree, and what it made is
    // what runs; `up` starts every operator in the dataflow's directory, against which
    // relative paths resolve.
    let config = O::configure(params, Path::new("."))?;
    if O::ANY_OUTPUTS {
        O::check_outputs(&config, node.name(), &declared_outputs(&node))
            .map_err(NodeError::operator)?;
    }
    tracing::debug!("{} starting", O::KIND);
    O::run(node, config)
}
