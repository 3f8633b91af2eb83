//! `hitl-flow up`: host the discovery router, start every operator in its own process, supervise
//! them (restart policy, critical operators), stop them in order.
//!
//! Start order is consumers first (so their subscriptions exist when producers start); stop order
//! is producers first (so consumers — the recorder above all — drain what was sent).

mod follow;
mod router;

use std::time::Duration;

use tokio::sync::{mpsc, watch};

pub use crate::supervise::Interrupts;
pub use follow::{follow_flow, reports_episodes, summary_of, WatchError};
pub use router::{host_router, host_router_with};

use crate::{
    remote::{self, Remotes},
    spec::PlannedOperator,
    supervise::{supervise, Ended, Event, FlowEvent, Logs, Pids},
};

/// How `up` runs a flow.
#[derive(Debug, Clone)]
pub struct UpOptions {
    /// Stop the flow (in order, exit 0) after this long.
    pub timeout: Option<Duration>,
    /// How long an operator has to exit after SIGTERM before it is killed.
    pub grace: Duration,
    /// End the flow (in order) when this operator finishes; its success is the flow's.
    pub until: Option<String>,
}

/// How a flow ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FlowEnd {
    /// Ctrl-C or SIGTERM.
    Interrupted,
    TimedOut,
    /// Every operator (or the `until` operator) exited on its own, successfully.
    Completed,
    /// The caller's stop condition was met (`up --episodes`); says which.
    Reached(String),
    /// An operator failed for good or a critical operator ended.
    Failed(String),
}

impl FlowEnd {
    pub fn is_success(&self) -> bool {
        !matches!(self, FlowEnd::Failed(_))
    }
}

/// Runs the operators until the flow ends — or `stop_when` resolves, with the reason — then
/// stops what is still running, in order. Must run on a current-thread runtime: children get a
/// parent-death signal tied to the thread that started them, and that thread must live as long
/// as the flow.
///
/// The operators `remotes` names are run by their machine's agent (already started there by
/// [`crate::remote::Remote::start`]): each is followed and stopped in the flow's order like a
/// local one, its restarts left to the agent's supervisor. `interrupts` is listened to from
/// before the caller announced the flow, so Ctrl-C right after `flow_started` stops it in order.
pub async fn run_placed(
    operators: Vec<PlannedOperator>,
    remotes: &Remotes,
    options: &UpOptions,
    logs: &Logs,
    mut interrupts: Interrupts,
    stop_when: impl std::future::Future<Output = String>,
) -> FlowEnd {
    let (events_tx, mut events) = mpsc::channel::<Event>(64);
    let mut stops = Vec::new();
    let pids = Pids::default();
    for op in operators.iter().rev() {
        let (stop_tx, stop_rx) = watch::channel(false);
        stops.push((op.id.clone(), stop_tx));
        match remotes.get(&op.id) {
            Some(remote) => {
                tokio::spawn(remote::follow(
                    op.clone(),
                    std::sync::Arc::clone(remote),
                    options.grace,
                    stop_rx,
                    events_tx.clone(),
                ));
            }
            None => {
                tokio::spawn(supervise(
                    op.clone(),
                    logs.clone(),
                    options.grace,
                    stop_rx,
                    events_tx.clone(),
                    pids.clone(),
                ));
            }
        }
    }
    stops.reverse(); // now in stop order: producers first
    drop(events_tx);

    let mut running: Vec<String> = operators.iter().map(|op| op.id.clone()).collect();
    let timeout = async {
        match options.timeout {
            Some(t) => tokio::time::sleep(t).await,
            None => std::future::pending().await,
        }
    };
    tokio::pin!(timeout);
    tokio::pin!(stop_when);
    let mut end = loop {
        tokio::select! {
            () = interrupts.recv() => break FlowEnd::Interrupted,
            () = &mut timeout => break FlowEnd::TimedOut,
            reason = &mut stop_when => break FlowEnd::Reached(reason),
            event = events.recv() => {
                let Some(Event { id, ended, critical }) = event else { break FlowEnd::Completed };
                running.retain(|r| r != &id);
                match ended {
                    Ended::Failed(reason) => break FlowEnd::Failed(format!("operator '{id}' {reason}")),
                    Ended::Finished if options.until.as_ref() == Some(&id) => break FlowEnd::Completed,
                    Ended::Finished if critical => break FlowEnd::Failed(format!("critical operator '{id}' exited")),
                    Ended::Finished | Ended::Stopped => {}
                }
                if running.is_empty() {
                    break FlowEnd::Completed;
                }
            }
        }
    };
    let why = match &end {
        FlowEnd::Interrupted => "interrupted".to_owned(),
        FlowEnd::TimedOut => "timeout reached".to_owned(),
        FlowEnd::Completed => match &options.until {
            Some(until) => format!("'{until}' finished"),
            None => "all operators finished".to_owned(),
        },
        FlowEnd::Failed(reason) | FlowEnd::Reached(reason) => reason.clone(),
    };
    if !running.is_empty() {
        logs.event(&FlowEvent::FlowStopping {
            reason: why.clone(),
        });
        logs.launcher(&format!(
            "stopping the flow ({why}): {}",
            running.join(", ")
        ));
    }
    for (id, stop) in &stops {
        if !running.contains(id) {
            continue;
        }
        let _ = stop.send(true);
        // Wait for this operator before stopping the next: shutdown is ordered.
        while let Some(event) = events.recv().await {
            running.retain(|r| r != &event.id);
            if let (Ended::Failed(reason), true) = (&event.ended, end.is_success()) {
                end = FlowEnd::Failed(format!("operator '{}' {reason}", event.id));
            }
            if &event.id == id {
                break;
            }
        }
    }
    end
}
