//! One flow's operators on an agent: started with the launcher's own supervisor (restart
//! policy, process groups, parent-death signal), each one's end reported to the GCS, stopped
//! one by one in the GCS's order — and, when the owning GCS is gone, stopped in order by the
//! agent itself once the vehicle has had the time to fail safe on its own.

use std::time::Duration;

use tokio::sync::{mpsc, watch};
use zenoh::{sample::SampleKind, Session};

use hitl_sdk::keys;

use crate::{
    remote::protocol::{Ending, How},
    spec::PlannedOperator,
    supervise::{supervise, Ended, Event, Logs, Pids},
};

/// What the agent asks of a running flow.
#[derive(Debug)]
pub(crate) enum Command {
    /// Stop this operator (the GCS stops the flow in its order, across machines).
    StopOne(String),
    /// Stop every operator in order; `failure` reports each as failed with this reason.
    StopAll { failure: Option<String> },
}

/// Everything one flow on the agent needs.
pub(crate) struct FlowRun {
    pub agent: String,
    pub flow: String,
    pub owner: String,
    /// Dependency order (producers first): started in reverse, stopped in this order.
    pub operators: Vec<PlannedOperator>,
    pub grace: Duration,
    /// How long the vehicle gets to fail safe after the owner is gone.
    pub hold: Duration,
    pub logs: Logs,
    pub session: Session,
    pub pids: Pids,
}

/// Runs the flow until all its operators have ended.
pub(crate) async fn run(flow: FlowRun, mut commands: mpsc::Receiver<Command>) {
    let FlowRun {
        agent,
        flow: name,
        owner,
        operators,
        grace,
        hold,
        logs,
        session,
        pids,
    } = flow;
    let publisher = session
        .declare_publisher(keys::agent_event(&agent, &name))
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .await;
    let report = |ending: Ending| {
        if let Ok(publisher) = &publisher {
            if let Ok(bytes) = serde_json::to_vec(&ending) {
                let _ = zenoh::Wait::wait(publisher.put(bytes));
            }
        }
    };
    // The owner's token: gone (lease expired, the GCS ended or was cut off) or back.
    let (owner_tx, mut owner_seen) = mpsc::channel::<bool>(16);
    let _owner_watch = session
        .liveliness()
        .declare_subscriber(keys::owner(&name, &owner))
        .callback(move |sample| {
            let _ = owner_tx.try_send(sample.kind() == SampleKind::Put);
        })
        .await;

    let (events_tx, mut events) = mpsc::channel::<Event>(64);
    let mut stops = Vec::new();
    for op in operators.iter().rev() {
        let (stop_tx, stop_rx) = watch::channel(false);
        stops.push((op.id.clone(), stop_tx));
        tokio::spawn(supervise(
            op.clone(),
            logs.clone(),
            grace,
            stop_rx,
            events_tx.clone(),
            pids.clone(),
        ));
    }
    stops.reverse();
    drop(events_tx);
    let mut running: Vec<String> = operators.iter().map(|op| op.id.clone()).collect();
    let how = |ended: Ended, failure: &Option<String>| match (ended, failure) {
        (Ended::Stopped, Some(reason)) => How::Failed(reason.clone()),
        (Ended::Stopped, None) => How::Stopped,
        (Ended::Finished, _) => How::Finished,
        (Ended::Failed(reason), _) => How::Failed(reason),
    };

    let mut holding: Option<tokio::time::Instant> = None;
    let failure = loop {
        let hold_over = async {
            match holding {
                Some(until) => tokio::time::sleep_until(until).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            event = events.recv() => {
                let Some(Event { id, ended, .. }) = event else { break None };
                running.retain(|r| *r != id);
                report(Ending { operator: id, how: how(ended, &None) });
                if running.is_empty() {
                    break None;
                }
            }
            command = commands.recv() => match command {
                Some(Command::StopOne(id)) => {
                    if let Some((_, stop)) = stops.iter().find(|(s, _)| *s == id) {
                        let _ = stop.send(true);
                    }
                }
                Some(Command::StopAll { failure }) => break failure,
                None => break None,
            },
            seen = owner_seen.recv() => match seen {
                Some(false) if holding.is_none() => {
                    logs.launcher(&format!(
                        "the owner of flow '{name}' (`up` {owner}) is gone: the vehicle fails safe on \
                         its own (its watchdog hovers, then lands); stopping this machine's operators \
                         in {:.1} s unless it comes back",
                        hold.as_secs_f64()
                    ));
                    holding = Some(tokio::time::Instant::now() + hold);
                }
                Some(true) if holding.is_some() => {
                    logs.launcher(&format!(
                        "the owner of flow '{name}' (`up` {owner}) is back: the flow goes on (control \
                         returns through the arbiter)"
                    ));
                    holding = None;
                }
                _ => {}
            },
            () = hold_over => {
                logs.launcher(&format!(
                    "the owner of flow '{name}' did not come back within {:.1} s: stopping {} in order",
                    hold.as_secs_f64(),
                    running.join(", ")
                ));
                break Some(format!("stopped by agent '{agent}': the owning `up` ({owner}) was gone"));
            }
        }
    };
    // Ordered stop: producers first, each awaited before the next.
    for (id, stop) in &stops {
        if !running.contains(id) {
            continue;
        }
        let _ = stop.send(true);
        while let Some(Event {
            id: ended_id,
            ended,
            ..
        }) = events.recv().await
        {
            running.retain(|r| *r != ended_id);
            let done = ended_id == *id;
            report(Ending {
                operator: ended_id,
                how: how(ended, &failure),
            });
            if done {
                break;
            }
        }
    }
    logs.launcher(&format!(
        "flow '{name}' has no more operators on this machine"
    ));
}

/// How long the vehicle gets to fail safe after the owner is gone: the longest `land_timeout_s`
/// among the operators' params (the vehicle driver's own watchdog lands then) plus time to come
/// down, or [`DEFAULT_HOLD`] when none says; never more than [`MAX_HOLD`].
pub(crate) fn failsafe_hold(operators: &[PlannedOperator]) -> Duration {
    let land = operators
        .iter()
        .filter_map(|op| op.wiring.params.get("land_timeout_s")?.as_f64())
        .filter(|s| s.is_finite() && *s > 0.0)
        .fold(None, |longest: Option<f64>, s| {
            Some(longest.map_or(s, |l| l.max(s)))
        });
    match land {
        Some(s) => Duration::try_from_secs_f64(s)
            .map_or(MAX_HOLD, |land| land.saturating_add(LANDING))
            .min(MAX_HOLD),
        None => DEFAULT_HOLD,
    }
}

/// Time for a vehicle to come down once its watchdog lands it.
const LANDING: Duration = Duration::from_secs(5);
/// The hold when no operator names its landing timeout.
const DEFAULT_HOLD: Duration = Duration::from_secs(10);
/// The longest hold, whatever the params say.
const MAX_HOLD: Duration = Duration::from_secs(60);
