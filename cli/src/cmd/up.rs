mod episodes;
mod owner;

use std::{io::Write, path::PathBuf, process::ExitCode, time::Duration};

use anyhow::Context;
use hitl_runtime::{
    launch::{self, FlowEnd, Logs, UpOptions},
    spec, zenoh_config,
};

/// Run a dataflow: validate it, start every operator as its own process, supervise them.
///
/// Operator output is prefixed with the operator's name. Ctrl-C (or SIGTERM) stops the flow in
/// order: producers first, each given --grace to exit before it is killed. No operator outlives
/// `up`, even when `up` is killed with SIGKILL.
///
/// Exit codes: 0 the flow ran and stopped cleanly (Ctrl-C, --timeout, --until, or every operator
/// finished); 1 the dataflow is invalid; 3 an operator failed for good or a critical one ended.
#[derive(Debug, clap::Args)]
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
    #[command(flatten)]
    port: super::PortArg,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let Some(dataflow) = super::load(&args.file) else {
        return Ok(ExitCode::from(super::EXIT_INVALID));
    };
    if let Some(until) = &args.until {
        anyhow::ensure!(
            dataflow.operator(until).is_some(),
            "--until {until}: the flow has no operator '{until}'"
        );
    }
    let zenoh = match &args.zenoh_config {
        Some(file) => {
            let text = std::fs::read_to_string(file)
                .with_context(|| format!("cannot read {}", file.display()))?;
            zenoh::Config::from_json5(&text).map_err(|e| {
                anyhow::anyhow!("{}: not a valid Zenoh configuration: {e}", file.display())
            })?;
            serde_json::Value::String(text)
        }
        None => {
            let mut config = zenoh_config::peer(args.port.port);
            if let Some(overlay) = &dataflow.zenoh {
                zenoh_config::merge(&mut config, overlay);
            }
            config
        }
    };
    let exe = std::env::current_exe()
        .context("cannot find the hitl-flow executable to start built-in operators")?;
    let operators = spec::plan(&dataflow, &crate::builtins::all(), &exe, &zenoh);
    if args.print_env {
        // One shell line per operator, as `up` would start it: its directory, its whole
        // environment (the flow file, the `env:` entries, the wiring) and its command.
        let quote = |text: &str| format!("'{}'", text.replace('\'', r"'\''"));
        let mut out = std::io::stdout().lock();
        for op in &operators {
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
                hitl_runtime::wiring::ENV_VAR,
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
    let logs = Logs::new(&operators.iter().map(|op| op.id.clone()).collect::<Vec<_>>());
    let router = launch::host_router(args.port.port)
        .map_err(|e| anyhow::anyhow!("cannot start the discovery router: {e}"))?;
    let _claim = owner::claim(&dataflow.name, args.port)?;
    // Only once the flow is ours: a refused `up` must not move `latest` off the running one.
    let log_root = args
        .log_dir
        .clone()
        .unwrap_or_else(launch::default_log_root);
    let (logs, log_dir) = match launch::LogFiles::create(&log_root, &dataflow.name) {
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
    match &router {
        Some(_) => logs.launcher(&format!(
            "flow '{}': {} operators, router on 127.0.0.1:{}",
            dataflow.name,
            operators.len(),
            args.port.port
        )),
        None => logs.launcher(&format!(
            "flow '{}': {} operators, joining the router already on 127.0.0.1:{}",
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
    // Current-thread: children's parent-death signal is tied to the thread that spawned them.
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let episodes = match args.episodes {
        Some(n) => {
            let keys = task_status_keys(&operators);
            anyhow::ensure!(
                !keys.is_empty(),
                "--episodes: no operator of flow '{}' publishes TaskStatus (add a `task` operator)",
                dataflow.name
            );
            Some(episodes::watch(keys, n, args.port, logs.clone())?)
        }
        None => None,
    };
    let stop_when = async {
        match episodes {
            Some(summary) => summary
                .await
                .unwrap_or_else(|_| "episode watcher ended".into()),
            None => std::future::pending().await,
        }
    };
    let end = runtime.block_on(launch::run(operators, &options, &logs, stop_when));
    drop(router);
    Ok(match end {
        FlowEnd::Failed(reason) => {
            logs.launcher(&format!("flow '{}' failed: {reason}", dataflow.name));
            ExitCode::from(super::EXIT_FLOW_FAILED)
        }
        other => {
            logs.launcher(&format!(
                "flow '{}' stopped cleanly ({})",
                dataflow.name,
                match &other {
                    FlowEnd::Interrupted => "interrupted".to_owned(),
                    FlowEnd::TimedOut => "timeout".to_owned(),
                    FlowEnd::Reached(summary) => summary.clone(),
                    _ => "completed".to_owned(),
                }
            ));
            ExitCode::SUCCESS
        }
    })
}

/// Data keys of every output that carries TaskStatus.
fn task_status_keys(operators: &[hitl_runtime::spec::PlannedOperator]) -> Vec<String> {
    use hitl_schemas::Message;
    operators
        .iter()
        .flat_map(|op| op.wiring.outputs.values())
        .filter(|o| o.r#type.as_deref() == Some(hitl_schemas::TaskStatus::TYPE_NAME))
        .map(|o| o.key.clone())
        .collect()
}
