pub mod agent;
pub mod ask;
pub mod certs;
pub mod check;
#[cfg(feature = "recorder")]
pub mod episodes;
pub mod estop;
#[cfg(feature = "recorder")]
pub mod export;
pub mod graph;
pub mod logs;
#[cfg(feature = "recorder")]
pub mod metrics;
pub mod op;
pub mod overrides;
pub mod param;
#[cfg(feature = "player")]
pub mod play;
pub mod policy;
pub mod ps;
#[cfg(feature = "recorder")]
pub mod recover;
pub mod schema;
pub mod topic;
pub mod up;
pub mod view;

use std::path::Path;

use hitl_launch::spec::{self, Dataflow};

/// Exit code when a dataflow does not validate.
pub const EXIT_INVALID: u8 = 1;
/// Exit code when the flow ran and an operator failed.
pub const EXIT_FLOW_FAILED: u8 = 3;

/// Loads a dataflow with the command line's overrides, printing its diagnostics to stderr if it
/// does not validate.
pub fn load(path: &Path, overrides: &overrides::OverrideArgs) -> Option<Dataflow> {
    let loaded = overrides
        .overrides(path)
        .and_then(|overrides| spec::load_with(path, &crate::builtins::all(), &overrides));
    match loaded {
        Ok(dataflow) => Some(dataflow),
        Err(diagnostics) => {
            eprintln!("{diagnostics}");
            None
        }
    }
}

/// Asks the `run:` operators with `check: true` whether their params are fine (on this machine;
/// see `hitl_launch::self_check`); false, after printing their refusals, when one is not.
pub fn self_checked(dataflow: &Dataflow) -> anyhow::Result<bool> {
    let exe = std::env::current_exe()?;
    // The wiring they would get; they must not connect when checking, so no router is named.
    let planned = spec::plan(
        dataflow,
        &crate::builtins::all(),
        &exe,
        &serde_json::json!({}),
    );
    match hitl_launch::self_check::run(dataflow, &planned) {
        Ok(()) => Ok(true),
        Err(diagnostics) => {
            eprintln!("{diagnostics}");
            Ok(false)
        }
    }
}

/// How a tool reaches a running flow: the router `up` hosts on 127.0.0.1:--port, or, with
/// `--connect`, any Zenoh endpoint — a flow on another machine.
#[derive(Debug, clap::Args, Clone)]
pub struct RemoteArg {
    #[command(flatten)]
    pub port: PortArg,
    /// Reach the flow through this Zenoh endpoint instead of 127.0.0.1:--port, e.g.
    /// tcp/192.168.1.20:7450 for a flow whose `up` runs on that machine.
    #[arg(long, value_name = "ENDPOINT", env = "HITL_CONNECT")]
    pub connect: Option<String>,
    /// A secured flow: this machine's certificate directory (`hitl-flow certs issue NAME`).
    #[arg(long, value_name = "DIR", env = "HITL_TLS")]
    pub tls: Option<std::path::PathBuf>,
}

impl RemoteArg {
    /// Where the tool looks, for messages: `127.0.0.1:7450` or the endpoint.
    pub fn describe(&self) -> String {
        self.connect
            .clone()
            .unwrap_or_else(|| format!("127.0.0.1:{}", self.port.port))
    }
}

/// A client session on the flow `remote` names.
pub fn remote_session(remote: &RemoteArg) -> anyhow::Result<zenoh::Session> {
    use anyhow::Context;
    let identity = match &remote.tls {
        Some(dir) => Some(hitl_launch::security::Identity::load(dir)?),
        None => None,
    };
    let Some(endpoint) = &remote.connect else {
        return tool_session(remote.port, identity.as_ref());
    };
    let mut config = hitl_sdk::zenoh_config::tool(remote.port.port);
    config["connect"]["endpoints"] = serde_json::json!([endpoint]);
    if let Some(identity) = &identity {
        hitl_launch::security::secure(&mut config, identity)?;
    }
    let config = hitl_sdk::zenoh_config::to_config(&config).map_err(|e| {
        anyhow::anyhow!(
            "--connect {endpoint}: not a Zenoh endpoint ({e}); e.g. tcp/192.168.1.20:7450"
        )
    })?;
    open(config).with_context(|| {
        format!("no flow found: nothing answers at {endpoint} (is `hitl-flow up` running there, and the port open?{})", tls_hint(identity.is_some()))
    })
}

/// Shared `--port` option of every command that talks to a flow.
#[derive(Debug, clap::Args, Clone, Copy)]
pub struct PortArg {
    /// TCP port of the discovery router on 127.0.0.1 that `up` hosts and tools join.
    #[arg(long, env = "HITL_ROUTER_PORT", default_value_t = hitl_sdk::zenoh_config::DEFAULT_ROUTER_PORT)]
    pub port: u16,
}

/// A client session for inspection tools; on a secured flow when `identity` is given (TLS to
/// the router).
pub fn tool_session(
    port: PortArg,
    identity: Option<&hitl_launch::security::Identity>,
) -> anyhow::Result<zenoh::Session> {
    use anyhow::Context;
    let mut config = hitl_sdk::zenoh_config::tool(port.port);
    if let Some(identity) = identity {
        hitl_launch::security::secure(&mut config, identity)?;
    }
    let config = hitl_sdk::zenoh_config::to_config(&config).map_err(|e| anyhow::anyhow!("{e}"))?;
    open(config).with_context(|| {
        format!(
            "no flow found: nothing listens on 127.0.0.1:{} (is `hitl-flow up` running? other port: --port{})",
            port.port,
            tls_hint(identity.is_some())
        )
    })
}

fn open(config: zenoh::Config) -> anyhow::Result<zenoh::Session> {
    use zenoh::Wait;
    zenoh::open(config)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// A secured flow answers only TLS with a certificate of its CA, and a plain one only TCP.
fn tls_hint(secured: bool) -> &'static str {
    if secured {
        "; is the flow secured, with certificates of the same lab CA?"
    } else {
        "; a secured flow needs --tls DIR"
    }
}

/// `flow/op/output` → `hitl/flow/op/output`; full keys pass through.
pub fn full_key(key: &str) -> String {
    if key.starts_with("hitl/") {
        key.to_owned()
    } else {
        format!("hitl/{key}")
    }
}
