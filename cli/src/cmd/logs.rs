//! `hitl-flow logs FLOW/OPERATOR [-f]`: an operator's log from the files `up` keeps, after the
//! terminal is gone (a crash, a headless run, a flow started by a script).

use std::{
    io::{BufRead, BufReader, Seek, SeekFrom, Write},
    path::{Path, PathBuf},
    process::ExitCode,
    time::Duration,
};

use anyhow::Context;

/// Print an operator's log from the files `hitl-flow up` writes on this machine.
///
/// Every run of `up` keeps each operator's lines (and its own, as `hitl-flow`) in
/// DIR/<flow>/<run>/<operator>.log, each line stamped with its UTC time; DIR/<flow>/latest is the
/// newest run. `hitl-flow logs FLOW` lists the runs and the logs of the newest;
/// `hitl-flow logs FLOW/OPERATOR` prints one log, `-f` follows it while the flow runs.
/// Operators a flow places on another machine log there (the agent's own files) and to this
/// ground station, which keeps their lines as AGENT/OPERATOR: `hitl-flow logs FLOW/drone1/sim`.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow logs sim-goto-tag                  # the runs, and the logs of the newest\n  \
    hitl-flow logs sim-goto-tag/arbiter          # the arbiter's log of the newest run\n  \
    hitl-flow logs sim-goto-tag/policy -f        # follow it while the flow runs\n  \
    hitl-flow logs sim-goto-tag/hitl-flow --run 2026-12-15T01-40-29.123Z-4242")]
pub struct Args {
    /// FLOW to list its runs, FLOW/OPERATOR for one log (`hitl-flow` is the launcher's own).
    what: String,
    /// Keep printing lines as they are written, until Ctrl-C.
    #[arg(short, long)]
    follow: bool,
    /// Which run (a name `hitl-flow logs FLOW` lists); default the newest.
    #[arg(long, value_name = "RUN")]
    run: Option<String>,
    /// Where `up` keeps the logs.
    #[arg(long, value_name = "DIR", env = "HITL_LOG_DIR")]
    log_dir: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let root = args
        .log_dir
        .clone()
        .unwrap_or_else(hitl_launch::supervise::default_log_root);
    let (flow, operator) = match args.what.split_once('/') {
        Some((flow, operator)) => (flow, Some(operator)),
        None => (args.what.as_str(), None),
    };
    let flow_dir = root.join(flow);
    let runs = runs(&flow_dir).with_context(|| {
        format!(
            "no logs of flow '{flow}' in {} (a flow keeps them from its first `hitl-flow up`; \
             another place: --log-dir or HITL_LOG_DIR)",
            root.display()
        )
    })?;
    let run = match &args.run {
        Some(run) => {
            anyhow::ensure!(
                runs.contains(run),
                "flow '{flow}' has no run '{run}'; runs: {}",
                runs.join(", ")
            );
            flow_dir.join(run)
        }
        None => flow_dir.join("latest"),
    };
    let Some(operator) = operator else {
        return list(&runs, &run);
    };
    let file = run.join(format!("{operator}.log"));
    if !file.is_file() && args.follow && !logs_in(&run)?.is_empty() {
        // A running flow whose operator has not said anything yet: wait for its first line.
        eprintln!(
            "waiting for the first line of '{operator}' in run {}…",
            run_name(&run)
        );
        while !file.is_file() {
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    if !file.is_file() {
        let logs = logs_in(&run)?;
        anyhow::bail!(
            "no log of '{operator}' in run {}; logs: {}",
            run_name(&run),
            logs.join(", ")
        );
    }
    print(&file, args.follow)?;
    Ok(ExitCode::SUCCESS)
}

/// The runs of a flow, oldest first.
fn runs(flow_dir: &Path) -> std::io::Result<Vec<String>> {
    let mut runs: Vec<String> = std::fs::read_dir(flow_dir)?
        .filter_map(Result::ok)
        .filter(|e| e.path().is_dir() && !e.path().is_symlink())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    runs.sort();
    Ok(runs)
}

/// The operators that have a log in `run`.
fn logs_in(run: &Path) -> anyhow::Result<Vec<String>> {
    let mut logs: Vec<String> = std::fs::read_dir(run)
        .with_context(|| format!("cannot read {}", run.display()))?
        .filter_map(Result::ok)
        .filter_map(|e| {
            e.file_name()
                .to_string_lossy()
                .strip_suffix(".log")
                .map(str::to_owned)
        })
        .collect();
    logs.sort();
    Ok(logs)
}

/// The run a path (maybe `latest`) stands for.
fn run_name(run: &Path) -> String {
    std::fs::canonicalize(run)
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| run.display().to_string())
}

fn list(runs: &[String], run: &Path) -> anyhow::Result<ExitCode> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "runs (oldest first):")?;
    for run in runs {
        writeln!(out, "  {run}")?;
    }
    writeln!(out, "logs of {}:", run_name(run))?;
    for log in logs_in(run)? {
        writeln!(out, "  {log}")?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Prints `file`; with `follow`, then every line appended to it, as `tail -f` does.
fn print(file: &Path, follow: bool) -> anyhow::Result<()> {
    let mut reader = BufReader::new(
        std::fs::File::open(file).with_context(|| format!("cannot open {}", file.display()))?,
    );
    let mut out = std::io::stdout().lock();
    let mut line = String::new();
    loop {
        line.clear();
        let read = reader.read_line(&mut line)?;
        if read > 0 && line.ends_with('\n') {
            out.write_all(line.as_bytes())?;
            continue;
        }
        if !follow {
            out.write_all(line.as_bytes())?;
            return Ok(());
        }
        out.flush()?;
        // A partial last line waits for its end; the writer flushes whole lines.
        let back = i64::try_from(read).unwrap_or(0);
        reader.seek(SeekFrom::Current(-back))?;
        // Files have no wake-up for "more was written" short of inotify; a tenth of a second is
        // what `tail -f` waits too.
        std::thread::sleep(Duration::from_millis(100));
    }
}
