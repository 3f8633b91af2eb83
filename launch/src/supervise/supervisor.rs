//! One task per operator: start it, watch it, restart it per its policy, stop it on request.

use std::{
    collections::BTreeMap,
    process::ExitStatus,
    sync::{Arc, Mutex},
    time::Duration,
};

use tokio::sync::{mpsc, watch};

use super::{
    process::{is_realtime, signal_group, spawn, REALTIME_PRIORITY},
    restart::{decide, Decision, Exit},
    FlowEvent, Logs,
};
use crate::spec::PlannedOperator;

/// How an operator ended for good.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Ended {
    /// Exited successfully and is not restarted.
    Finished,
    /// Stopped by the launcher.
    Stopped,
    /// Failed and may not be restarted: why.
    Failed(String),
}

/// Each operator's current pid (0 between restarts), for whoever asks what runs (an agent's
/// `info`).
pub(crate) type Pids = Arc<Mutex<BTreeMap<String, u32>>>;

#[derive(Debug)]
pub(crate) struct Event {
    pub id: String,
    pub ended: Ended,
    pub critical: bool,
}

pub(crate) async fn supervise(
    op: PlannedOperator,
    logs: Logs,
    grace: Duration,
    mut stop: watch::Receiver<bool>,
    events: mpsc::Sender<Event>,
    pids: Pids,
) {
    let set_pid = |pid: u32| {
        pids.lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(op.id.clone(), pid);
    };
    let report = |ended| Event {
        id: op.id.clone(),
        ended,
        critical: op.critical,
    };
    let mut restarts = 0u32;
    loop {
        let mut child = match spawn(&op, &logs) {
            Ok(child) => child,
            Err(error) => {
                let _ = events
                    .send(report(Ended::Failed(format!(
                        "could not start `{}`: {error}",
                        op.command.join(" ")
                    ))))
                    .await;
                return;
            }
        };
        let pid = child.id().unwrap_or(0);
        set_pid(pid);
        logs.launcher(&format!("started '{}' (pid {pid})", op.id));
        logs.event(&FlowEvent::OperatorStarted {
            operator: op.id.clone(),
            pid,
        });
        if op.realtime && restarts == 0 {
            if is_realtime(pid) {
                logs.launcher(&format!(
                    "'{}' is on the control path: real-time scheduling (SCHED_FIFO {REALTIME_PRIORITY})",
                    op.id
                ));
            } else {
                logs.launcher(&format!(
                    "'{}' is on the control path but runs at normal priority: real-time \
                     scheduling needs root, CAP_SYS_NICE or an rtprio limit (docs/arbiter.md)",
                    op.id
                ));
            }
        }
        let status = tokio::select! {
            status = child.wait() => status,
            _ = stop.changed() => {
                signal_group(pid, libc::SIGTERM);
                let status = match tokio::time::timeout(grace, child.wait()).await {
                    Ok(status) => status,
                    Err(_) => {
                        logs.launcher(&format!("'{}' did not exit within {grace:?} of SIGTERM; killing it", op.id));
                        signal_group(pid, libc::SIGKILL);
                        child.wait().await
                    }
                };
                let what = describe_result(&status);
                logs.launcher(&format!("'{}' stopped ({what})", op.id));
                logs.event(&exited(&op.id, &status, false));
                // Death by our own signal is a stop; an error exit code is the operator's verdict
                // (a checker that did not get what it expected) and must not read as success.
                let failed = status.as_ref().is_ok_and(|s| s.code().is_some_and(|code| code != 0));
                let ended = if failed { Ended::Failed(format!("{what} while stopping")) } else { Ended::Stopped };
                let _ = events.send(report(ended)).await;
                return;
            }
        };
        set_pid(0);
        let exit = Exit::of(&status);
        let mut what = describe_result(&status);
        if exit == Exit::Permanent {
            what.push_str(" (a failure restarting cannot mend: not restarted)");
        }
        let decision = decide(&op.restart, exit, restarts);
        logs.event(&exited(
            &op.id,
            &status,
            matches!(decision, Decision::Restart(_)),
        ));
        match decision {
            Decision::Finished => {
                logs.launcher(&format!("'{}' finished ({what})", op.id));
                let _ = events.send(report(Ended::Finished)).await;
                return;
            }
            Decision::GiveUp => {
                let reason = if restarts == 0 {
                    what.clone()
                } else {
                    format!(
                        "{what} after {restarts} restart{} (max_restarts: {})",
                        if restarts == 1 { "" } else { "s" },
                        op.restart.max_restarts
                    )
                };
                logs.launcher(&format!("'{}' failed: {reason}", op.id));
                let _ = events.send(report(Ended::Failed(reason))).await;
                return;
            }
            Decision::Restart(wait) => {
                restarts += 1;
                logs.launcher(&format!(
                    "'{}' {what}; restarting in {} ms (restart {restarts} of {})",
                    op.id,
                    wait.as_millis(),
                    op.restart.max_restarts
                ));
                tokio::select! {
                    () = tokio::time::sleep(wait) => {}
                    _ = stop.changed() => {
                        let _ = events.send(report(Ended::Stopped)).await;
                        return;
                    }
                }
            }
        }
    }
}

fn exited(id: &str, status: &std::io::Result<ExitStatus>, restarting: bool) -> FlowEvent {
    use std::os::unix::process::ExitStatusExt;
    let status = status.as_ref().ok();
    FlowEvent::OperatorExited {
        operator: id.to_owned(),
        code: status.and_then(ExitStatus::code),
        signal: status.and_then(ExitStatusExt::signal),
        restarting,
    }
}

fn describe_result(status: &std::io::Result<ExitStatus>) -> String {
    use std::os::unix::process::ExitStatusExt;
    match status {
        Ok(status) => match (status.code(), status.signal()) {
            (Some(code), _) => format!("exited with code {code}"),
            (None, Some(signal)) => format!("killed by signal {signal}"),
            (None, None) => "exited".into(),
        },
        Err(error) => format!("could not be waited for: {error}"),
    }
}
