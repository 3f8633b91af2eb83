//! `hitl-flow view [FLOW]` and `up --view`: the Foxglove live view (hitl-view, docs/view.md).

use std::{net::SocketAddr, path::Path, process::ExitCode};

use anyhow::Context;
use hitl_sdk::keys;
use zenoh::Wait;

/// Show a running flow live in Foxglove or Lichtblick: a Foxglove WebSocket server.
///
/// Every output of FLOW becomes a channel (`/OPERATOR/OUTPUT`) as its first message arrives,
/// encoded exactly as the recorder records it, so the shipped layout
/// (configs/foxglove/goto-tag.json) shows a live flow and its recordings alike. Each client
/// gets the latest message of each channel it subscribed to; a client slower than the flow
/// misses camera frames first and is told so. Clients cannot publish into the flow; with
/// --allow-estop they may stop the vehicle, nothing else.
///
/// In Foxglove: Open connection → Foxglove WebSocket → ws://127.0.0.1:8765. Listening beyond
/// this machine (--listen 0.0.0.0:8765) shows the flow to anyone who can reach the port.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow view                                  # the one flow running here\n  \
    hitl-flow view sim-goto-tag --throttle sim/image=10\n  \
    hitl-flow up dataflows/sim-teleop.yaml --view   # fly it and watch it")]
pub struct Args {
    /// The flow's name (or its dataflow file); omitted: the one flow running.
    flow: Option<String>,
    /// Where Foxglove connects (ws://ADDRESS).
    #[arg(long, value_name = "ADDRESS", default_value_t = hitl_view::DEFAULT_LISTEN)]
    listen: SocketAddr,
    /// At most HZ messages a second of OPERATOR/OUTPUT reach the view, e.g. sim/image=10.
    /// Repeatable.
    #[arg(long, value_name = "OPERATOR/OUTPUT=HZ")]
    throttle: Vec<hitl_view::Throttle>,
    /// Offer one service, `/hitl/estop`: Foxglove's Service Call panel stops the vehicle (as
    /// `hitl-flow estop FLOW`; the reset stays on the command line). Off by default: without
    /// it no client can do anything to the flow.
    #[arg(long)]
    allow_estop: bool,
    #[command(flatten)]
    port: super::RemoteArg,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let session = super::remote_session(&args.port)?;
    // After the session: Zenoh's own warnings while it looks for the flow would say what the
    // error above says.
    hitl_sdk::init_logging();
    let flow = match args.flow.as_deref() {
        Some(given) if given.ends_with(".yaml") || given.ends_with(".yml") => {
            match super::load(Path::new(given), &Default::default()) {
                Some(dataflow) => dataflow.name,
                None => return Ok(ExitCode::from(super::EXIT_INVALID)),
            }
        }
        Some(name) => {
            anyhow::ensure!(
                keys::is_valid_name(name),
                "'{name}' is not a flow name (letters, digits, `_-.`; `hitl-flow ps` lists the running flows)"
            );
            name.to_owned()
        }
        None => the_running_flow(&session, &args.port)?,
    };
    let options = hitl_view::Options {
        flow: flow.clone(),
        listen: args.listen,
        throttles: args.throttle,
        allow_estop: args.allow_estop,
    };
    let view = hitl_view::View::start(&session, options)?;
    println!(
        "view of flow '{flow}': listening on ws://{}",
        view.local_addr()
    );
    view.wait();
    Ok(ExitCode::SUCCESS)
}

/// The name of the one flow whose operators are alive.
fn the_running_flow(session: &zenoh::Session, port: &super::RemoteArg) -> anyhow::Result<String> {
    let replies = session
        .liveliness()
        .get(keys::ALL_ALIVE)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut flows = std::collections::BTreeSet::new();
    while let Ok(reply) = replies.recv() {
        if let Some((flow, _)) = reply
            .result()
            .ok()
            .and_then(|sample| keys::parse_alive(sample.key_expr().as_str()))
        {
            flows.insert(flow.to_owned());
        }
    }
    let mut names = flows.into_iter();
    match (names.next(), names.next()) {
        (Some(flow), None) => Ok(flow),
        (None, _) => anyhow::bail!(
            "no flow runs at {}: start one (`hitl-flow up FILE --view` starts the view with it), or name it: `hitl-flow view FLOW`",
            port.describe()
        ),
        (Some(first), Some(second)) => {
            let rest: Vec<String> = names.collect();
            anyhow::bail!(
                "several flows run ({first}, {second}{}): name one, `hitl-flow view FLOW`",
                rest.iter().map(|n| format!(", {n}")).collect::<String>()
            )
        }
    }
}

/// `up --view`: the view of the flow `up` runs, in `up`'s own process (it ends with the flow).
pub fn beside(
    listen: Option<SocketAddr>,
    flow: &str,
    port: super::PortArg,
    identity: Option<&hitl_launch::security::Identity>,
) -> anyhow::Result<Option<(hitl_view::View, zenoh::Session)>> {
    let Some(listen) = listen else {
        return Ok(None);
    };
    let session = super::tool_session(port, identity)?;
    let options = hitl_view::Options {
        flow: flow.to_owned(),
        listen,
        throttles: Vec::new(),
        allow_estop: false,
    };
    let view = hitl_view::View::start(&session, options).context("up --view")?;
    Ok(Some((view, session)))
}
