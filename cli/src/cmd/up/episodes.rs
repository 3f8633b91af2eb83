//! `up --episodes N`: follow the flow's task outcomes, print each episode's, and stop the flow
//! once N episodes have ended, with a summary.

use std::collections::BTreeMap;

use hitl_launch::supervise::Logs;
use hitl_schemas::{TaskOutcome, TaskStatus};
use zenoh::Wait;

use super::super::PortArg;

/// Watches `keys` (the flow's TaskStatus outputs) from a thread of its own; the returned channel
/// yields the summary once `count` episodes have ended.
pub fn watch(
    keys: Vec<String>,
    count: u64,
    port: PortArg,
    identity: Option<&hitl_launch::security::Identity>,
    logs: Logs,
) -> anyhow::Result<tokio::sync::oneshot::Receiver<String>> {
    let session = super::super::tool_session(port, identity)?;
    // Every status output feeds one channel, in arrival order. Statuses come a few per second
    // and are drained at once; a flood from a misbehaving peer beyond the bound is dropped
    // rather than stalling Zenoh's thread.
    let (statuses, arrived) = std::sync::mpsc::sync_channel(1024);
    let subscribers = keys
        .iter()
        .map(|key| {
            let statuses = statuses.clone();
            session
                .declare_subscriber(key.as_str())
                .callback(move |sample| {
                    if let Ok(status) =
                        hitl_schemas::decode::<TaskStatus>(&sample.payload().to_bytes())
                    {
                        let _ = statuses.try_send(status);
                    }
                })
                .wait()
        })
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| anyhow::anyhow!("cannot follow the task's status: {e}"))?;
    let (done, summary) = tokio::sync::oneshot::channel();
    std::thread::Builder::new()
        .name("episodes".into())
        .spawn(move || {
            let _keep = (session, subscribers);
            let mut outcomes: Vec<TaskOutcome> = Vec::new();
            while (outcomes.len() as u64) < count {
                let Ok(status) = arrived.recv() else {
                    return;
                };
                if status.outcome == TaskOutcome::Running {
                    continue;
                }
                outcomes.push(status.outcome);
                logs.launcher(&format!(
                    "episode {} ({}/{count}): {} after {:.1} s — {}",
                    status.episode_id,
                    outcomes.len(),
                    status.outcome.name(),
                    status.elapsed_s,
                    status.detail
                ));
            }
            let _ = done.send(summary_of(&outcomes));
        })
        .map_err(|e| anyhow::anyhow!("cannot start the episode watcher thread: {e}"))?;
    Ok(summary)
}

/// `20 episodes: 17 success (85 %), 2 timeout, 1 collision`.
pub fn summary_of(outcomes: &[TaskOutcome]) -> String {
    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
    for o in outcomes {
        *counts.entry(o.name()).or_default() += 1;
    }
    let successes = counts.remove("success").unwrap_or(0);
    let rate = 100.0 * successes as f64 / outcomes.len().max(1) as f64;
    let mut text = format!(
        "{} episodes: {successes} success ({rate:.0} %)",
        outcomes.len()
    );
    for (name, n) in counts {
        text.push_str(&format!(", {n} {name}"));
    }
    text
}
