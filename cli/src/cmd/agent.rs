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
/// Secured by default: it needs --tls DIR (this machine's certificate, `hitl-flow certs issue
/// NAME`) and --allow-gcs NAME, and then listens on tcp/0.0.0.0:7451 unless told otherwise.
/// Without --tls it refuses to start unless given --insecure, and then listens only where
/// --listen says (there is no default): anyone who reaches an open agent can start programs
/// as the user it runs as.
///
/// It starts the built-in kinds of its own hitl-flow, and `run:` programs only as its
/// --allow-program, --allow-dir and --allow-interpreter say; relative paths stay under --root.
///
/// Addresses never go into the flow file: one side connects to the other. Either this agent
/// listens and `up --connect tcp/DRONE:7451` on the ground station, or this agent `--connect`s
/// to the ground station's `up --listen` endpoint. See docs/machines.md, which also has a
/// systemd unit, and docs/security.md.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow agent --name drone1 --tls /etc/hitl-flow/tls --allow-gcs gcs   # on tcp/0.0.0.0:7451\n  \
    hitl-flow agent --name drone1 --tls DIR --allow-gcs gcs --allow-dir /opt/flows/bin\n  \
    hitl-flow agent --name drone1 --tls DIR --allow-gcs gcs --allow-interpreter python3\n  \
    hitl-flow agent --name drone1 --tls DIR --allow-gcs gcs --connect tcp/192.168.1.10:7447\n  \
    hitl-flow agent --name drone1 --insecure --listen tcp/10.77.0.2:7451   # isolated network")]
pub struct Args {
    /// The agent's name, as flow files write it (`machines: { edge: { agent: NAME } }`).
    #[arg(long, value_name = "NAME")]
    name: String,
    /// Where a ground station's `up --connect` reaches this agent. Repeatable. Secured, the
    /// default is tcp/0.0.0.0:7451; with --insecure there is none: say where.
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Connect to a ground station (its `up --listen` endpoint) or a site router; retried
    /// until it answers, and again whenever the link comes back. Repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Where operators run: `run:` programs and files their params name (a model, a world)
    /// resolve relative to it, and a relative path cannot lead out of it. Default: the current
    /// directory.
    #[arg(long, value_name = "DIR")]
    root: Option<PathBuf>,
    /// A program `run:` operators may start, with any arguments: a path, or a name on this
    /// agent's PATH; symlinks resolved. Repeatable. An interpreter allowed here runs any code
    /// a flow gives it (`sh -c ...`): prefer --allow-interpreter.
    #[arg(long, value_name = "PROGRAM")]
    allow_program: Vec<String>,
    /// A directory whose programs `run:` operators may start (symlinks resolved, so a link
    /// out of it does not count); its scripts may also be run by an --allow-interpreter.
    /// Repeatable.
    #[arg(long, value_name = "DIR")]
    allow_dir: Vec<PathBuf>,
    /// An interpreter `run:` operators may start only as `INTERPRETER SCRIPT ARGS...`, SCRIPT
    /// a file under --root or an --allow-dir (no `-c CODE`, no option before it). Repeatable.
    #[arg(long, value_name = "PROGRAM")]
    allow_interpreter: Vec<String>,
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
    /// Run without --tls: no certificate, no access control. Anyone who reaches the agent's
    /// port can start the programs it allows, as this user. For an isolated network only;
    /// needs --listen or --connect.
    #[arg(long, conflicts_with = "tls")]
    insecure: bool,
    /// The loopback port this agent's operators (and `ps`, `topic` on this machine) use.
    #[command(flatten)]
    port: super::PortArg,
}

/// Where a secured agent listens when not told: every interface, port 7451.
const SECURED_LISTEN: &str = "tcp/0.0.0.0:7451";

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let root = match args.root {
        Some(root) => root,
        None => std::env::current_dir().context("cannot read the current directory")?,
    };
    // Resolved once: the allow-list compares real paths, and the root is one of them.
    let root = root.canonicalize().with_context(|| {
        format!(
            "--root {}: not a directory (operators run there and resolve relative paths against it)",
            root.display()
        )
    })?;
    anyhow::ensure!(
        root.is_dir(),
        "--root {}: not a directory (operators run there and resolve relative paths against it)",
        root.display()
    );
    let mut listen = args.listen;
    let security = match (args.tls, args.insecure) {
        (Some(dir), _) => {
            if listen.is_empty() {
                listen.push(SECURED_LISTEN.to_owned());
            }
            Some((hitl_launch::security::Identity::load(&dir)?, args.allow_gcs))
        }
        (None, false) => anyhow::bail!(
            "agent '{}' needs --tls DIR: without it anyone who reaches its port can run programs \
             on this machine as this user. Make the certificates (`hitl-flow certs init`, \
             `hitl-flow certs issue {} GCS`, docs/security.md) and start it with --tls DIR \
             --allow-gcs GCS; or, on an isolated network only, with --insecure --listen ENDPOINT",
            args.name,
            args.name
        ),
        (None, true) => {
            anyhow::ensure!(
                !listen.is_empty() || !args.connect.is_empty(),
                "--insecure needs --listen ENDPOINT or --connect ENDPOINT: an open agent has no \
                 default address and listens only where told (an address of the isolated \
                 network, not tcp/0.0.0.0)"
            );
            eprintln!(
                "WARN agent '{}' is --insecure: anyone who reaches {} can start the programs it \
                 allows as user {}, and read and command its flows; use it on an isolated \
                 network only (docs/security.md)",
                args.name,
                listen
                    .iter()
                    .chain(&args.connect)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", "),
                user()
            );
            None
        }
    };
    let allowed = agent::Allowed::new(
        &args.allow_program,
        &args.allow_interpreter,
        &args.allow_dir,
    )?;
    let options = agent::AgentOptions {
        security,
        name: args.name,
        listen,
        connect: args.connect,
        port: args.port.port,
        root,
        log_root: args
            .log_dir
            .unwrap_or_else(hitl_launch::supervise::default_log_root),
        exe: std::env::current_exe()
            .context("cannot find the hitl-flow executable to start built-in operators")?,
        allowed,
    };
    agent::serve(options, crate::builtins::all())?;
    Ok(ExitCode::SUCCESS)
}

/// Who the agent runs as, for the warning: the name from the environment, and the uid.
fn user() -> String {
    #[expect(unsafe_code, reason = "getuid(2) has no preconditions and cannot fail")]
    // SAFETY: see reason above.
    let uid = unsafe { libc::getuid() };
    match std::env::var("USER") {
        Ok(name) if !name.is_empty() => format!("'{name}' (uid {uid})"),
        _ => format!("uid {uid}"),
    }
}
