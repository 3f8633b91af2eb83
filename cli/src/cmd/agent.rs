//! `hitl-flow agent --name NAME`: the companion computer's side of a flow that spans machines.

use std::{path::PathBuf, process::ExitCode};

use anyhow::Context;
use hitl_launch::agent;

/// Run the operators that flows place on this machine (the companion computer of a drone).
///
/// One long-running process per machine, found by its name: a flow file gives a machine
/// `agent: NAME` and places operators there with `machine:`; `hitl-flow up` on the ground
/// station asks this agent to start them, and follows them as if they ran beside it. The agent
/// supervises them exactly as `up` does (restart policy, ordered stop, no operator outlives the
/// agent, even when it is killed) and sends their log lines to the ground station, which prints
/// them as `NAME/OPERATOR`; it also keeps them in files here (`hitl-flow logs` reads them).
///
/// It obeys only the `up` that owns the flow. When that `up` is gone — ended, killed, or cut
/// off — the vehicle driver's own watchdog hovers and lands it; the agent waits for that (the
/// driver's land_timeout_s plus 5 s) and then stops the flow's operators in order.
///
/// Addresses never go into the flow file: one side connects to the other. Either this agent
/// listens (default tcp/0.0.0.0:7451) and `up --connect tcp/DRONE:7451` on the ground station,
/// or this agent `--connect`s to the ground station's `up --listen` endpoint. See
/// docs/machines.md, which also has a systemd unit.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow agent --name drone1                              # listens on tcp/0.0.0.0:7451\n  \
    hitl-flow agent --name drone1 --root /opt/flows            # relative paths resolve there\n  \
    hitl-flow agent --name drone1 --connect tcp/192.168.1.10:7447   # reach the GCS instead\n  \
    hitl-flow agent --name drone1 --tls /etc/hitl-flow/tls --allow-gcs gcs   # secured (docs/security.md)")]
pub struct Args {
    /// The agent's name, as flow files write it (`machines: { edge: { agent: NAME } }`).
    #[arg(long, value_name = "NAME")]
    name: String,
    /// Where a ground station's `up --connect` reaches this agent. Repeatable.
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/0.0.0.0:7451")]
    listen: Vec<String>,
    /// Connect to a ground station (its `up --listen` endpoint) or a site router; retried
    /// until it answers, and again whenever the link comes back. Repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Where operators run: `run:` programs and files their params name (a model, a world)
    /// resolve relative to it. Default: the current directory.
    #[arg(long, value_name = "DIR")]
    root: Option<PathBuf>,
    /// Where each flow's log files go: DIR/<flow>/<run>/<operator>.log.
    #[arg(long, value_name = "DIR", env = "HITL_LOG_DIR")]
    log_dir: Option<PathBuf>,
    /// Secure this agent: its certificate directory (`hitl-flow certs issue NAME`, NAME its
    /// --name). Every link is then mutual TLS with the lab CA, and it runs secured flows only.
    #[arg(long, value_name = "DIR", env = "HITL_TLS", requires = "allow_gcs")]
    tls: Option<PathBuf>,
    /// With --tls: a ground station's certificate name that may run flows here (its `up
    /// --tls`). Repeatable. No other certificate of the lab may start or stop anything.
    #[arg(long, value_name = "NAME", requires = "tls")]
    allow_gcs: Vec<String>,
    /// The loopback port this agent's operators (and `ps`, `topic` on this machine) use.
    #[command(flatten)]
    port: super::PortArg,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let root = match args.root {
        Some(root) => root,
        None => std::env::current_dir().context("cannot read the current directory")?,
    };
    let root = std::path::absolute(&root).unwrap_or(root);
    anyhow::ensure!(
        root.is_dir(),
        "--root {}: not a directory (operators run there and resolve relative paths against it)",
        root.display()
    );
    let security = match args.tls {
        Some(dir) => Some((hitl_launch::security::Identity::load(&dir)?, args.allow_gcs)),
        None => None,
    };
    let options = agent::AgentOptions {
        security,
        name: args.name,
        listen: args.listen,
        connect: args.connect,
        port: args.port.port,
        root,
        log_root: args
            .log_dir
            .unwrap_or_else(hitl_launch::supervise::default_log_root),
        exe: std::env::current_exe()
            .context("cannot find the hitl-flow executable to start built-in operators")?,
    };
    agent::serve(options, crate::builtins::all())?;
    Ok(ExitCode::SUCCESS)
}
