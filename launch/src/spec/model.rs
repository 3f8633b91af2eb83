use std::{collections::BTreeMap, path::PathBuf};

use hitl_sdk::InputMode;

use crate::spec::Loc;

/// A parsed dataflow file. Positions are kept so later checks can point at the text.
#[derive(Debug, Clone)]
pub struct Dataflow {
    pub name: String,
    /// The file it came from; relative paths in it resolve against its directory.
    pub path: PathBuf,
    pub machines: Vec<MachineSpec>,
    /// In file order.
    pub operators: Vec<OperatorSpec>,
    /// The `zenoh:` section, merged over the default operator configuration.
    pub zenoh: Option<serde_json::Value>,
    /// `clock:`: whose time the flow runs on, and where the file says so.
    pub clock: (Clock, Loc),
    /// What the command line changed (`--set policy.model=x.onnx`, in order): kept with every
    /// recording and shown by `up --print-env`.
    pub overrides: Vec<String>,
}

impl Dataflow {
    pub fn operator(&self, id: &str) -> Option<&OperatorSpec> {
        self.operators.iter().find(|op| op.id == id)
    }

    /// Directory relative paths resolve against.
    pub fn base_dir(&self) -> PathBuf {
        match self.path.parent() {
            Some(dir) if !dir.as_os_str().is_empty() => dir.to_path_buf(),
            _ => PathBuf::from("."),
        }
    }
}

/// Whose time a flow runs on (`clock:`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Clock {
    /// The wall clock (the default): what a vehicle and a human need.
    #[default]
    Wall,
    /// The simulator's: fixed steps, each begun once every operator has handled the last
    /// (lock-step), as fast as the machine goes; for headless experiments.
    Sim,
}

#[derive(Debug, Clone)]
pub struct MachineSpec {
    pub name: String,
    /// Name of the `hitl-flow agent` that runs this machine's operators (absent: this machine).
    pub agent: Option<String>,
    pub loc: Loc,
}

/// What runs an operator.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Exec {
    /// `op: KIND` — compiled into `hitl-flow`, run as `hitl-flow op KIND`.
    Builtin(String),
    /// `run: PROGRAM` or `run: [PROGRAM, ARGS...]` — any executable.
    Run(Vec<String>),
}

#[derive(Debug, Clone)]
pub struct OperatorSpec {
    pub id: String,
    pub loc: Loc,
    pub exec: Exec,
    pub exec_loc: Loc,
    pub inputs: Vec<InputSpec>,
    /// Declared outputs (`run:` operators); built-in kinds declare theirs in code.
    pub outputs: Vec<OutputDecl>,
    pub params: serde_json::Value,
    pub params_loc: Loc,
    /// Position of every param by path (`a.b`, `list[0]`), for pointing at a bad one.
    pub param_locs: BTreeMap<String, Loc>,
    /// Params set from outside the file (`--set`, `--params`): path → where, for errors.
    pub param_origins: BTreeMap<String, crate::spec::Origin>,
    pub restart: Restart,
    pub critical: bool,
    /// `control_path:` as written; unset, the kind's own ([`hitl_sdk::Operator::CONTROL_PATH`]).
    pub control_path: Option<bool>,
    /// `check: true`: the `run:` program checks its own params when run with `--check`
    /// (`hitl-flow check` and `up` ask it before anything starts).
    pub self_check: bool,
    pub machine: Option<(String, Loc)>,
    pub env: BTreeMap<String, String>,
}

#[derive(Debug, Clone)]
pub struct InputSpec {
    pub name: String,
    pub loc: Loc,
    pub from_operator: String,
    pub from_output: String,
    pub mode: Option<InputMode>,
    pub queue: Option<usize>,
    /// Expected type (`run:` operators may declare it; built-ins know it).
    pub r#type: Option<String>,
}

#[derive(Debug, Clone)]
pub struct OutputDecl {
    pub name: String,
    pub r#type: Option<String>,
    pub loc: Loc,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RestartPolicy {
    #[default]
    Never,
    OnFailure,
    Always,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Restart {
    pub policy: RestartPolicy,
    /// Restarts allowed before the flow fails.
    pub max_restarts: u32,
    /// Wait before the first restart; doubles each time, capped at 5 s.
    pub backoff_ms: u64,
}

impl Default for Restart {
    fn default() -> Self {
        Restart {
            policy: RestartPolicy::Never,
            max_restarts: 3,
            backoff_ms: 250,
        }
    }
}
