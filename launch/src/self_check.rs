//! A `run:` operator's own check of its params (`check: true`): its program run once with
//! `--check` appended, in the directory and with the environment `up` would give it, before
//! anything starts. `hitl-flow check` and `up` ask every such operator that runs on this
//! machine; one that exits non-zero refused its params, and its error lines become a DF007
//! pointing at its `params:`. The program must not connect or start anything in this mode.

use std::{
    io::Read,
    process::{Command, Stdio},
    time::{Duration, Instant},
};

use crate::spec::{Code, Dataflow, Diagnostic, Diagnostics, PlannedOperator};

/// How long a program may take to check its params (an interpreter's start-up and imports).
pub const CHECK_TIMEOUT: Duration = Duration::from_secs(30);

/// The argument appended to the operator's command.
pub const CHECK_ARG: &str = "--check";

/// Asks each local operator of `planned` whose spec says `check: true`; the refusals, as
/// diagnostics of the flow file (read again for their context), or `Ok` when none refused.
pub fn run(dataflow: &Dataflow, planned: &[PlannedOperator]) -> Result<(), Diagnostics> {
    let mut errors = Vec::new();
    for op in &dataflow.operators {
        if !op.self_check || op.machine.is_some() {
            continue;
        }
        let Some(plan) = planned.iter().find(|p| p.id == op.id) else {
            continue;
        };
        if let Err(why) = ask(plan) {
            let message = format!("operator '{}' refused its params: {why}", op.id);
            // At the param it names, where the file (or the command line) sets it.
            let diagnostic = match named_param(&why) {
                Some(path) => crate::spec::param_diagnostic(op, path, message),
                None => Diagnostic::new(Code::InvalidParams, op.params_loc, message),
            };
            errors.push(diagnostic.hint(format!(
                "its own check (`{} {CHECK_ARG}`, `check: true`) said so; fix the param it names",
                plan.command.join(" ")
            )));
        }
    }
    if errors.is_empty() {
        return Ok(());
    }
    let text = std::fs::read_to_string(&dataflow.path).unwrap_or_default();
    Err(Diagnostics::new(&dataflow.path, &text, errors))
}

/// Runs one operator's check; its error lines when it refuses (or cannot be asked).
fn ask(plan: &PlannedOperator) -> Result<(), String> {
    let (program, args) = plan
        .command
        .split_first()
        .ok_or_else(|| "it has no command".to_owned())?;
    let mut child = Command::new(program)
        .args(args)
        .arg(CHECK_ARG)
        .current_dir(&plan.cwd)
        .envs(&plan.env)
        .env(hitl_sdk::wiring::ENV_VAR, plan.wiring.to_json())
        .env("HITL_FLOW", &plan.wiring.flow)
        .env("HITL_OPERATOR", &plan.id)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot run `{program}`: {e}"))?;
    let deadline = Instant::now() + CHECK_TIMEOUT;
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(20)),
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!(
                    "no answer to `{CHECK_ARG}` within {CHECK_TIMEOUT:?}"
                ));
            }
            Err(e) => return Err(format!("cannot wait for it: {e}")),
        }
    };
    let mut stderr = String::new();
    if let Some(mut pipe) = child.stderr.take() {
        // A refusal is a few lines; more is cut, not waited for.
        let _ = pipe.by_ref().take(64 << 10).read_to_string(&mut stderr);
    }
    if status.success() {
        return Ok(());
    }
    Err(refusal(&stderr).unwrap_or_else(|| format!("`{CHECK_ARG}` exited with {status}")))
}

/// The param a refusal names first (`param 'window.x': …`), if any.
fn named_param(refusal: &str) -> Option<&str> {
    let (_, rest) = refusal.split_once("param '")?;
    rest.split_once('\'').map(|(path, _)| path)
}

/// The error lines of a refusal (those at ERROR level, else the last line), joined.
fn refusal(stderr: &str) -> Option<String> {
    let errors: Vec<&str> = stderr
        .lines()
        .filter_map(|l| l.trim_start().strip_prefix("ERROR"))
        .map(str::trim)
        .collect();
    if !errors.is_empty() {
        return Some(errors.join("; "));
    }
    stderr
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .map(str::to_owned)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refusal_is_its_error_lines_or_its_last_line() {
        assert_eq!(
            refusal(" INFO x\nERROR param 'window': too big\nERROR second\n").as_deref(),
            Some("param 'window': too big; second")
        );
        assert_eq!(refusal("Traceback\n  boom\n\n").as_deref(), Some("boom"));
        assert_eq!(refusal(""), None);
        assert_eq!(
            named_param("param 'window.x': bad; param 'y'"),
            Some("window.x")
        );
        assert_eq!(named_param("no such file"), None);
    }
}
