//! What the GCS's `up` and an agent say to each other, as JSON over Zenoh queries
//! (`hitl/@agent/<name>/{info,start,stop}`) and publications (`.../log/<flow>`,
//! `.../event/<flow>`). Every request carries [`PROTOCOL`]; an agent refuses another.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use hitl_sdk::wiring::Wiring;

use crate::spec::{Restart, RestartPolicy};

/// Version of this protocol. Raised whenever a message changes shape or meaning.
pub const PROTOCOL: u32 = 3;

/// The hitl-flow version both sides report, for the refusal message.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The answer to `info`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Info {
    pub protocol: u32,
    pub version: String,
    pub agent: String,
    pub host: String,
    pub pid: u32,
    /// Where relative paths of its operators resolve.
    pub root: String,
    /// The built-in kinds its hitl-flow has.
    pub kinds: Vec<String>,
    /// What it runs now.
    pub flows: Vec<FlowInfo>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FlowInfo {
    pub flow: String,
    /// The owning `up` (`<host>-<pid>`).
    pub owner: String,
    /// Operators still running, with the pid of their current process (0 between restarts).
    pub operators: BTreeMap<String, u32>,
}

/// `start`: run these operators of `flow` for the `up` that owns it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StartRequest {
    pub protocol: u32,
    pub version: String,
    pub flow: String,
    /// The requester's owner token name (`<host>-<pid>`, `hitl/<flow>/@up/<owner>`), which it
    /// holds on the session it sends this request on.
    pub owner: String,
    /// Random, new for every request: an agent obeys a request once, never its replay. (The
    /// proof of who sent it travels beside it, as the query's attachment:
    /// [`crate::security::proof::Proof`].)
    pub nonce: String,
    /// How long an operator has to exit after SIGTERM.
    pub grace_ms: u64,
    /// In start order (consumers first).
    pub operators: Vec<RemoteOperator>,
}

/// `check`: could these operators of `flow` run on the agent? Nothing starts; the answer says
/// what would refuse them (`hitl-flow check` asks it).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct CheckRequest {
    pub protocol: u32,
    pub version: String,
    pub flow: String,
    pub operators: Vec<RemoteOperator>,
}

/// One operator as the flow file says, for the agent to resolve on its machine.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RemoteOperator {
    pub id: String,
    pub exec: RemoteExec,
    pub env: BTreeMap<String, String>,
    pub wiring: Wiring,
    pub restart: RemoteRestart,
    pub critical: bool,
    pub realtime: bool,
    /// Files its params name that travel with it ([`hitl_sdk::Operator::SHIPPED_FILES`]), by
    /// param name.
    #[serde(default)]
    pub files: BTreeMap<String, ShippedFile>,
}

/// A file sent along with an operator: its name where it came from and its bytes (base64, so
/// the request stays JSON).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct ShippedFile {
    pub name: String,
    pub base64: String,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RemoteExec {
    /// A built-in kind of the agent's own hitl-flow.
    Builtin(String),
    /// A program and its arguments, as written; relative paths resolve under the agent's root.
    Run(Vec<String>),
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub struct RemoteRestart {
    pub policy: RemotePolicy,
    pub max_restarts: u32,
    pub backoff_ms: u64,
}

#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum RemotePolicy {
    Never,
    OnFailure,
    Always,
}

impl From<Restart> for RemoteRestart {
    fn from(r: Restart) -> Self {
        RemoteRestart {
            policy: match r.policy {
                RestartPolicy::Never => RemotePolicy::Never,
                RestartPolicy::OnFailure => RemotePolicy::OnFailure,
                RestartPolicy::Always => RemotePolicy::Always,
            },
            max_restarts: r.max_restarts,
            backoff_ms: r.backoff_ms,
        }
    }
}

impl From<RemoteRestart> for Restart {
    fn from(r: RemoteRestart) -> Self {
        Restart {
            policy: match r.policy {
                RemotePolicy::Never => RestartPolicy::Never,
                RemotePolicy::OnFailure => RestartPolicy::OnFailure,
                RemotePolicy::Always => RestartPolicy::Always,
            },
            max_restarts: r.max_restarts,
            backoff_ms: r.backoff_ms,
        }
    }
}

/// `stop`: stop one operator of `flow` (in the GCS's order), or all of them (`operator: None`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct StopRequest {
    pub protocol: u32,
    pub flow: String,
    pub owner: String,
    pub operator: Option<String>,
    /// As a start's: obeyed once. Signed as a start is, by the ground station that started the
    /// flow, on a secured agent.
    pub nonce: String,
}

/// The answer to `start` and `stop`: done, or why not.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct Answer {
    pub ok: bool,
    pub message: String,
}

/// A line one of the flow's operators (or the agent, as `hitl-flow`) logged.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct LogLine {
    pub name: String,
    pub line: String,
}

/// How one operator ended for good on the agent.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct Ending {
    pub operator: String,
    pub how: How,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum How {
    Finished,
    Stopped,
    Failed(String),
}
