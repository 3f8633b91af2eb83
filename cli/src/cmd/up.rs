mod owner;
pub(super) mod placement;
pub(super) mod secure;

use std::{io::Write, path::PathBuf, process::ExitCode, time::Duration};

use anyhow::Context;
use hitl_launch::{
    agent,
    remote::Remotes,
    spec,
    supervise::{Events, FlowEvent, Logs},
    up::{self, FlowEnd, UpOptions},
};
use hitl_sdk::zenoh_config;

/// Run a dataflow: validate it, start every operator as its own process, supervise them.
///
/// Operator output is prefixed with the operator's name. Ctrl-C (or SIGTERM) stops the flow in
/// order: producers first, each given --grace to exit before it is killed. No operator outlives
/// `up`, even when `up` is killed with SIGKILL.
///
/// Operators placed on a machine with `agent: NAME` are started there by `hitl-flow agent --name
/// NAME`, found by name once one side connects to the other (`--connect tcp/DRONE:7451`, or
/// the agent's --connect to this `up`'s --listen); their lines are printed as NAME/OPERATOR.
/// `up` fails within seconds, naming it, when an agent does not answer or refuses, or when a
/// remote operator does not appear on the network (docs/machines.md).
///
/// Exit codes: 0 the flow ran and stopped cleanly (Ctrl-C, --timeout, --until, or every operator
/// finished); 1 the dataflow is invalid, or it cannot start (a refusal, an agent missing); 3 an
/// operator failed for good or a critical one ended.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow up dataflows/sim-goto-tag.yaml --episodes 10\n  \
    hitl-flow up dataflows/sim-goto-tag.yaml --set policy.model=my.onnx --set recorder.dir=/data/runs\n  \
    hitl-flow up field.yaml --connect tcp/192.168.1.20:7451     # the drone's agent listens there\n  \
    hitl-flow up field.yaml --listen tcp/0.0.0.0:7447           # the drone's agent --connects here")]
pub struct Args {
    /// The dataflow YAML.
    file: PathBuf,
    /// Stop the flow after this many seconds (headless runs).
    #[arg(long, value_name = "SECONDS")]
    timeout: Option<f64>,
    /// Stop the flow once this operator finishes; its success is the flow's.
    #[arg(long, value_name = "OPERATOR")]
    until: Option<String>,
    /// Stop the flow after this many episodes have ended (needs an operator that publishes
    /// TaskStatus, like `task`); prints each outcome and a summary.
    #[arg(long, value_name = "N")]
    episodes: Option<u64>,
    /// Seconds an operator has to exit after SIGTERM before it is killed.
    #[arg(long, value_name = "SECONDS", default_value_t = 5.0)]
    grace: f64,
    /// A whole Zenoh configuration (JSON5) for the operators, replacing the default peer setup.
    #[arg(long, value_name = "FILE")]
    zenoh_config: Option<PathBuf>,
    /// Print each operator's command and environment instead of running the flow.
    #[arg(long)]
    print_env: bool,
    /// Where each run's log files go: DIR/<flow>/<run>/<operator>.log, DIR/<flow>/latest the
    /// newest run (`hitl-flow logs` reads them).
    #[arg(long, value_name = "DIR", env = "HITL_LOG_DIR")]
    log_dir: Option<PathBuf>,
    /// Join another machine: an agent's --listen endpoint (tcp/192.168.1.20:7451) or a site
    /// router. Retried until it answers, and whenever the link comes back. Repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Also accept other machines here (an agent started with --connect to this endpoint,
    /// `ps --connect` from another machine), e.g. tcp/0.0.0.0:7447. Repeatable.
    #[arg(long, value_name = "ENDPOINT")]
    listen: Vec<String>,
    /// Secure the flow: mutual TLS on every link with this ground station's certificate
    /// directory (`hitl-flow certs issue NAME`), and access control that lets only this
    /// ground station command the vehicle (docs/security.md). Agents need --tls too.
    #[arg(long, value_name = "DIR", env = "HITL_TLS")]
    tls: Option<PathBuf>,
    /// Also write what happens as one JSON object per line on stdout (operator started with
    /// its pid, ready, exited with its code; episode started and ended with its outcome;
    /// failsafe or e-stop entered; flow stopping and stopped); the log lines move to stderr.
    /// For scripts and tests to wait on; the shapes are in docs/dataflow.md.
    #[arg(long, value_name = "FORMAT")]
    events: Option<EventsFormat>,
    /// Also serve the Foxglove live view of the flow (`hitl-flow view`) on ADDRESS, by
    /// default 127.0.0.1:8765 (docs/view.md).
    #[arg(long, value_name = "ADDRESS", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    view: Option<std::net::SocketAddr>,
    #[command(flatten)]
    overrides: super::overrides::OverrideArgs,
    #[command(flatten)]
    port: super::PortArg,
}

/// How `--events` writes events.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum EventsFormat {
    /// One JSON object per line.
    Json,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Some(dataflow) = super::load(&args.file, &args.overrides) else {
        return Ok(ExitCode::from(super::EXIT_INVALID));
    };
    if !super::self_checked(&dataflow)? {
        return Ok(ExitCode::from(super::EXIT_INVALID));
    }
    if let Some(until) = &args.until {
        anyhow::ensure!(
            dataflow.operator(until).is_some(),
            "--until {until}: the flow has no operator '{until}'"
        );
    }
    // Which machines' agents run which operators; only their names matter before planning.
    let remote_flow = dataflow.operators.iter().any(|op| {
        op.machine.as_ref().is_some_and(|(machine, _)| {
            dataflow
                .machines
                .iter()
                .any(|m| &m.name == machine && m.agent.is_some())
        })
    });
    let security = match &args.tls {
        Some(dir) => Some(secure::flow_security(&dataflow, dir)?),
        None => None,
    };
    let zenoh = match &args.zenoh_config {
        Some(_) if security.is_some() => {
            return Err(hitl_launch::security::SecurityError::WholeConfigFile.into())
        }
        Some(file) => {
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("cannot read {}", file.display()))?;
            zenoh::Config::from_json5(&text).map_err(|e| {
                anyhow::anyhow!("{}: not a valid Zenoh configuration: {e}", file.display())
            })?;
            serde_json::Value::String(text)
        }
        None => operator_config(&dataflow, args.port.port, remote_flow, security.as_ref())?,
    };
    let exe = std::env::current_exe()
        .context("cannot find the hitl-flow executable to start built-in operators")?;
    let operators = spec::plan(&dataflow, &crate::builtins::all(), &exe, &zenoh);
    let machines = placement::remote_machines(&dataflow, &operators);
    if args.print_env {
        // One shell line per operator, as `up` would start it: its directory, its whole
        // environment (the flow file, the `env:` entries, the wiring) and its command.
        let quote = |text: &str| format!("'{}'", text.replace('\'', r"'\''"));
        let mut out = std::io::stdout().lock();
        let changes: String = dataflow
            .overrides
            .iter()
            .map(|change| format!("# override: {change}\n"))
            .collect();
        match out.write_all(changes.as_bytes()) {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => return Ok(ExitCode::SUCCESS),
            other => other?,
        }
        for op in &operators {
            if let Some(machine) = machines.iter().find(|m| m.operators.contains(&op.id)) {
                let written = writeln!(
                    out,
                    "# {}: placed on machine '{}', started there by agent '{}'\n",
                    op.id, machine.name, machine.agent
                );
                match written {
                    Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => break,
                    other => other?,
                }
                continue;
            }
            let env: Vec<String> = op
                .env
                .iter()
                .map(|(name, value)| format!("{name}={} ", quote(value)))
                .collect();
            let command: Vec<String> = op.command.iter().map(|word| quote(word)).collect();
            let written = writeln!(
                out,
                "# {}\ncd {} && {}{}={} {}\n",
                op.id,
                quote(&op.cwd.display().to_string()),
                env.concat(),
                hitl_sdk::wiring::ENV_VAR,
                quote(&op.wiring.to_json()),
                command.join(" ")
            );
            match written {
                // The reader went away (`| head`): done, as any Unix tool.
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => break,
                other => other?,
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    // Remote operators print as `drone1/sim`, their agent's own lines as `drone1`.
    let mut names: Vec<String> = Vec::new();
    for op in &operators {
        match machines.iter().find(|m| m.operators.contains(&op.id)) {
            Some(machine) => names.push(format!("{}/{}", machine.agent, op.id)),
            None => names.push(op.id.clone()),
        }
    }
    names.extend(machines.iter().map(|m| m.agent.clone()));
    let logs = match args.events {
        Some(EventsFormat::Json) => Logs::new(&names).with_events(Events::json_lines()),
        None => Logs::new(&names),
    };
    let across = remote_flow || !args.connect.is_empty() || !args.listen.is_empty();
    let mut router_config = if across {
        agent::config::router(args.port.port, &args.listen, &args.connect)
    } else {
        zenoh_config::router(args.port.port)
    };
    if let Some(security) = &security {
        security.apply(&mut router_config)?;
    }
    let router = up::host_router_with(args.port.port, &router_config)
        .map_err(|e| anyhow::anyhow!("cannot start the discovery router: {e}"))?;
    anyhow::ensure!(
        router.is_some() || (args.connect.is_empty() && args.listen.is_empty()),
        "--connect/--listen need this up's own router, but 127.0.0.1:{} is taken (another          `hitl-flow up` or agent on this machine?): choose another --port",
        args.port.port
    );
    // Current-thread: children's parent-death signal is tied to the thread that spawned them.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let session = match machines.is_empty() {
        true => None,
        false => {
            let identity = security.as_ref().map(|s| &s.identity);
            let session = super::tool_session(args.port, identity)?;
            // First: the link to each machine is up before the flow's owner is asked.
            runtime.block_on(placement::find_agents(&session, &dataflow.name, &machines))?;
            Some(session)
        }
    };
    let claim = owner::claim(&dataflow.name, args.port, across, security.as_ref())?;
    // Only once the flow is ours: a refused `up` must not move `latest` off the running one.
    let log_root = args
        .log_dir
        .clone()
        .unwrap_or_else(hitl_launch::supervise::default_log_root);
    let (logs, log_dir) = match hitl_launch::supervise::LogFiles::create(&log_root, &dataflow.name)
    {
        Ok(files) => {
            let dir = files.dir().to_owned();
            (logs.with_files(files), Some(dir))
        }
        Err(error) => {
            logs.launcher(&format!(
                "cannot keep log files in {}: {error}; logging to the terminal only \
                 (--log-dir or HITL_LOG_DIR to choose another place)",
                log_root.display()
            ));
            (logs, None)
        }
    };
    let elsewhere: String = machines
        .iter()
        .map(|m| format!(" ({} on agent '{}')", m.operators.len(), m.agent))
        .collect();
    match &router {
        Some(_) => logs.launcher(&format!(
            "flow '{}': {} operators{elsewhere}, router on 127.0.0.1:{}",
            dataflow.name,
            operators.len(),
            args.port.port
        )),
        None => logs.launcher(&format!(
            "flow '{}': {} operators{elsewhere}, joining the router already on 127.0.0.1:{}",
            dataflow.name,
            operators.len(),
            args.port.port
        )),
    }
    if let Some(dir) = &log_dir {
        logs.launcher(&format!(
            "logs in {} (`hitl-flow logs {}/OPERATOR`)",
            dir.display(),
            dataflow.name
        ));
    }
    // Before any operator starts: a taken port fails `up` with nothing to stop.
    let identity = security.as_ref().map(|s| &s.identity);
    let view = super::view::beside(args.view, &dataflow.name, args.port, identity)?;
    if let Some((view, _)) = &view {
        logs.launcher(&format!(
            "live view on ws://{} (docs/view.md)",
            view.local_addr()
        ));
    }
    let options = UpOptions {
        timeout: args
            .timeout
            .map(Duration::try_from_secs_f64)
            .transpose()
            .context("--timeout must be a positive number of seconds")?,
        grace: Duration::try_from_secs_f64(args.grace)
            .context("--grace must be a positive number of seconds")?,
        until: args.until,
    };
    let remotes = match &session {
        Some(session) => runtime.block_on(placement::start(
            session,
            &dataflow,
            &operators,
            &machines,
            &claim.id,
            security.as_ref().map(|s| &s.identity),
            &logs,
            options.grace,
        ))?,
        None => Remotes::new(),
    };
    if args.episodes.is_some() {
        anyhow::ensure!(
            up::reports_episodes(&operators),
            "--episodes: no operator of flow '{}' publishes TaskStatus (add a `task` operator)",
            dataflow.name
        );
    }
    let episodes = match args.episodes.is_some() || logs.events_enabled() {
        true => {
            let identity = security.as_ref().map(|s| &s.identity);
            let session = super::tool_session(args.port, identity)?;
            Some(up::follow_flow(
                session,
                &dataflow.name,
                &operators,
                args.episodes,
                logs.clone(),
            )?)
        }
        false => None,
    };
    // Listen before announcing: whoever waits for `flow_started` may press Ctrl-C at once.
    let interrupts = {
        let _runtime = runtime.enter();
        up::Interrupts::listen()
    };
    logs.event(&FlowEvent::FlowStarted {
        flow: dataflow.name.clone(),
        operators: operators.iter().map(|op| op.id.clone()).collect(),
    });
    let stop_when = async {
        match episodes {
            Some(summary) => summary
                .await
                .unwrap_or_else(|_| "episode watcher ended".into()),
            None => std::future::pending().await,
        }
    };
    let end = runtime.block_on(up::run_placed(
        operators, &remotes, &options, &logs, interrupts, stop_when,
    ));
    drop(view);
    drop(remotes);
    drop(session);
    drop(claim);
    drop(router);
    Ok(match end {
        FlowEnd::Failed(reason) => {
            logs.launcher(&format!("flow '{}' failed: {reason}", dataflow.name));
            logs.event(&FlowEvent::FlowStopped {
                clean: false,
                reason,
            });
            ExitCode::from(super::EXIT_FLOW_FAILED)
        }
        other => {
            let reason = match other {
                FlowEnd::Interrupted => "interrupted".to_owned(),
                FlowEnd::TimedOut => "timeout".to_owned(),
                FlowEnd::Reached(summary) => summary,
                _ => "completed".to_owned(),
            };
            logs.launcher(&format!(
                "flow '{}' stopped cleanly ({reason})",
                dataflow.name
            ));
            logs.event(&FlowEvent::FlowStopped {
                clean: true,
                reason,
            });
            ExitCode::SUCCESS
        }
    })
}

/// The Zenoh configuration of the flow's operators: a peer of the router on `port`, reaching
/// other machines' operators directly when the flow spans machines, the file's `zenoh:`
/// section over it, secured when `security` is given.
pub(super) fn operator_config(
    dataflow: &spec::Dataflow,
    port: u16,
    across: bool,
    security: Option<&hitl_launch::security::Secured>,
) -> anyhow::Result<serde_json::Value> {
    let mut config = zenoh_config::peer(port);
    if across {
        // Operators on two machines connect to each other directly.
        agent::config::across_machines(&mut config);
    }
    if let Some(overlay) = &dataflow.zenoh {
        zenoh_config::merge(&mut config, overlay);
    }
    if let Some(security) = security {
        security.apply(&mut config)?;
    }
    Ok(config)
}
