pub mod bench;
pub mod check;
pub mod estop;
pub mod graph;
pub mod logs;
pub mod op;
pub mod policy;
pub mod ps;
pub mod schema;
pub mod topic;
pub mod up;

use std::path::Path;

use hitl_runtime::spec::{self, Dataflow};

/// Exit code when a dataflow does not validate.
pub const EXIT_INVALID: u8 = 1;
/// Exit code when the flow ran and an operator failed.
pub const EXIT_FLOW_FAILED: u8 = 3;

/// Loads a dataflow, printing its diagnostics to stderr if it does not validate.
pub fn load(path: &Path) -> Option<Dataflow> {
    match spec::load(path, &crate::builtins::all()) {
        Ok(dataflow) => Some(dataflow),
        Err(diagnostics) => {
            eprintln!("{diagnostics}");
            None
        }
    }
}

/// Shared `--port` option of every command that talks to a flow.
#[derive(Debug, clap::Args, Clone, Copy)]
pub struct PortArg {
    /// TCP port of the discovery router on 127.0.0.1 that `up` hosts and tools join.
    #[arg(long, env = "HITL_ROUTER_PORT", default_value_t = hitl_runtime::zenoh_config::DEFAULT_ROUTER_PORT)]
    pub port: u16,
}

/// A client session for inspection tools.
pub fn tool_session(port: PortArg) -> anyhow::Result<zenoh::Session> {
    use anyhow::Context;
    use zenoh::Wait;
    let config =
        hitl_runtime::zenoh_config::to_config(&hitl_runtime::zenoh_config::tool(port.port))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    zenoh::open(config)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("no flow found: nothing listens on 127.0.0.1:{} (is `hitl-flow up` running? other port: --port)", port.port))
}

/// `flow/op/output` → `hitl/flow/op/output`; full keys pass through.
pub fn full_key(key: &str) -> String {
    if key.starts_with("hitl/") {
        key.to_owned()
    } else {
        format!("hitl/{key}")
    }
}
