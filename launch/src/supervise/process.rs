//! Starting one operator process so that it can never outlive the launcher.

#![expect(
    unsafe_code,
    reason = "pre_exec is the only way to set the parent-death signal and process group"
)]

use std::process::Stdio;

use tokio::{
    io::{AsyncBufReadExt, AsyncRead, BufReader},
    process::{Child, Command},
};

use hitl_sdk::wiring;

use super::Logs;
use crate::spec::PlannedOperator;

/// Real-time priority of control-path operators (SCHED_FIFO, 1–99): above every normal
/// process, low among real-time ones so the kernel's own threads keep theirs.
pub(crate) const REALTIME_PRIORITY: libc::c_int = 10;

/// Spawns `op` with its wiring in the environment, in its own process group, with SIGTERM as
/// its parent-death signal (so a SIGKILLed launcher leaves no orphan), output piped to `logs`.
/// A control-path operator (`op.realtime`) asks for SCHED_FIFO, which its threads inherit;
/// where that is not allowed it runs as any other, and [`is_realtime`] tells.
pub(crate) fn spawn(op: &PlannedOperator, logs: &Logs) -> std::io::Result<Child> {
    let (program, args) = op
        .command
        .split_first()
        .ok_or_else(|| std::io::Error::other("empty command"))?;
    let mut command = Command::new(program);
    command
        .args(args)
        .current_dir(&op.cwd)
        .envs(&op.env)
        .env(wiring::ENV_VAR, op.wiring.to_json())
        .env("HITL_FLOW", &op.wiring.flow)
        .env("HITL_OPERATOR", &op.id)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .kill_on_drop(true);
    let launcher = std::process::id();
    let realtime = op.realtime;
    // SAFETY: between fork and exec only async-signal-safe calls are made (setpgid, prctl,
    // getppid, sched_setscheduler, _exit), and no memory is allocated.
    unsafe {
        command.pre_exec(move || {
            libc::setpgid(0, 0);
            if realtime {
                let param = libc::sched_param {
                    sched_priority: REALTIME_PRIORITY,
                };
                // Without CAP_SYS_NICE (or an rtprio limit) this fails: normal scheduling.
                libc::sched_setscheduler(0, libc::SCHED_FIFO, &param);
            }
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            // The launcher may have died before prctl took effect.
            if u32::try_from(libc::getppid()).ok() != Some(launcher) {
                libc::_exit(1);
            }
            Ok(())
        });
    }
    let mut child = command.spawn()?;
    if let Some(stdout) = child.stdout.take() {
        tokio::spawn(pump(stdout, op.id.clone(), logs.clone()));
    }
    if let Some(stderr) = child.stderr.take() {
        tokio::spawn(pump(stderr, op.id.clone(), logs.clone()));
    }
    Ok(child)
}

async fn pump(stream: impl AsyncRead + Unpin, id: String, logs: Logs) {
    let mut lines = BufReader::new(stream).lines();
    while let Ok(Some(line)) = lines.next_line().await {
        logs.operator(&id, &line);
    }
}

/// Whether process `pid` runs with real-time scheduling.
pub(crate) fn is_realtime(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: sched_getscheduler only reads the policy of a process; a stale pid yields -1.
    unsafe { libc::sched_getscheduler(pid) == libc::SCHED_FIFO }
}

/// Sends `signal` to the operator's whole process group.
pub(crate) fn signal_group(pid: u32, signal: libc::c_int) {
    if let Ok(pid) = libc::pid_t::try_from(pid) {
        // SAFETY: kill has no memory-safety preconditions; a stale pid only yields ESRCH.
        unsafe {
            libc::kill(-pid, signal);
        }
    }
}
