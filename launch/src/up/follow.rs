//! What `up` follows on the flow's own data, beside supervising processes: each episode's
//! outcome (for `--episodes N` and its summary), and — with `--events json` — episodes started,
//! arbiters entering failsafe or e-stop, operators' liveliness. One thread, fed by Zenoh
//! callbacks through one bounded channel.

use std::collections::BTreeMap;

use hitl_schemas::{ControlTick, EpisodeEvent, EpisodeEventKind, Message, TaskOutcome, TaskStatus};
use hitl_sdk::keys;
use zenoh::{sample::SampleKind, Session, Wait};

use crate::{
    spec::PlannedOperator,
    supervise::{FlowEvent, Logs},
};

/// Why the flow cannot be followed.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    #[error("cannot follow the flow's {what}: {source}")]
    Subscribe {
        what: &'static str,
        source: zenoh::Error,
    },
    #[error("cannot start the thread that follows the flow: {0}")]
    Thread(std::io::Error),
}

/// What arrived, in arrival order.
enum Seen {
    Status(String, TaskStatus),
    Episode(String, EpisodeEvent),
    Tick(String, ControlTick),
    Alive(String, bool),
}

/// Follows `flow` on `session` from a thread of its own. With `count`, the returned channel
/// yields the summary once that many episodes have ended; without, it never resolves.
pub fn follow_flow(
    session: Session,
    flow: &str,
    operators: &[PlannedOperator],
    count: Option<u64>,
    logs: Logs,
) -> Result<tokio::sync::oneshot::Receiver<String>, WatchError> {
    // Statuses, events and ticks are drained at once; a flood from a misbehaving peer beyond
    // the bound is dropped rather than stalling Zenoh's thread.
    let (seen, arrived) = std::sync::mpsc::sync_channel::<Seen>(1024);
    let mut keep = Vec::new();
    let follow_all = logs.events_enabled();
    for key in outputs_of::<TaskStatus>(operators) {
        let seen = seen.clone();
        keep.push(subscribe(
            &session,
            &key,
            "task status",
            move |op, bytes| {
                if let Ok(status) = hitl_schemas::decode::<TaskStatus>(bytes) {
                    let _ = seen.try_send(Seen::Status(op, status));
                }
            },
        )?);
    }
    if follow_all {
        for key in outputs_of::<EpisodeEvent>(operators) {
            let seen = seen.clone();
            keep.push(subscribe(
                &session,
                &key,
                "episode events",
                move |op, bytes| {
                    if let Ok(event) = hitl_schemas::decode::<EpisodeEvent>(bytes) {
                        let _ = seen.try_send(Seen::Episode(op, event));
                    }
                },
            )?);
        }
        for key in outputs_of::<ControlTick>(operators) {
            let seen = seen.clone();
            keep.push(subscribe(
                &session,
                &key,
                "control ticks",
                move |op, bytes| {
                    if let Ok(tick) = hitl_schemas::decode::<ControlTick>(bytes) {
                        let _ = seen.try_send(Seen::Tick(op, tick));
                    }
                },
            )?);
        }
    }
    let alive = match follow_all {
        true => {
            let seen = seen.clone();
            Some(
                session
                    .liveliness()
                    .declare_subscriber(keys::all_alive(flow))
                    .history(true)
                    .callback(move |sample| {
                        if let Some((_, operator)) = keys::parse_alive(sample.key_expr().as_str()) {
                            let up = sample.kind() == SampleKind::Put;
                            let _ = seen.try_send(Seen::Alive(operator.to_owned(), up));
                        }
                    })
                    .wait()
                    .map_err(|source| WatchError::Subscribe {
                        what: "operators' liveliness",
                        source,
                    })?,
            )
        }
        false => None,
    };
    drop(seen);
    let (done, summary) = tokio::sync::oneshot::channel();
    std::thread::Builder::new()
        .name("up-watch".into())
        .spawn(move || {
            let _keep = (session, keep, alive);
            let mut follower = Follower {
                logs,
                count,
                outcomes: Vec::new(),
                states: BTreeMap::new(),
                started: BTreeMap::new(),
                done: Some(done),
            };
            while let Ok(seen) = arrived.recv() {
                follower.on(seen);
            }
        })
        .map_err(WatchError::Thread)?;
    Ok(summary)
}

/// The watcher thread's state.
struct Follower {
    logs: Logs,
    count: Option<u64>,
    outcomes: Vec<TaskOutcome>,
    /// Each arbiter's last control state, to report a change once, and the last episode its
    /// ticks named (the tick that enters failsafe or e-stop already names none: the episode
    /// ends on it).
    states: BTreeMap<String, (String, u64)>,
    /// Episodes reported started, per arbiter: it re-sends `Started` until the vehicle confirms.
    started: BTreeMap<String, u64>,
    done: Option<tokio::sync::oneshot::Sender<String>>,
}

impl Follower {
    fn on(&mut self, seen: Seen) {
        match seen {
            Seen::Status(operator, status) => self.status(operator, status),
            Seen::Episode(operator, event) if event.kind == EpisodeEventKind::Started => {
                if self.started.get(&operator) == Some(&event.episode_id) {
                    return;
                }
                self.started.insert(operator.clone(), event.episode_id);
                self.logs.event(&FlowEvent::EpisodeStarted {
                    operator,
                    episode: event.episode_id,
                    kind: event.episode_kind.name().to_owned(),
                });
            }
            Seen::Episode(..) => {}
            // A tick without a state is no arbiter's (a peer's malformed one): it must not make
            // the state look changed.
            Seen::Tick(_, tick) if tick.state.is_empty() => {}
            Seen::Tick(operator, tick) => {
                let (last_state, last_episode) = self.states.get(&operator).cloned().unzip();
                let episode = match tick.episode_id {
                    0 => last_episode.unwrap_or(0),
                    id => id,
                };
                let entered = last_state.as_deref() != Some(tick.state.as_str());
                self.states
                    .insert(operator.clone(), (tick.state.clone(), episode));
                if entered && matches!(tick.state.as_str(), "failsafe" | "e_stop") {
                    self.logs.event(&FlowEvent::SafetyState {
                        operator,
                        state: tick.state,
                        episode,
                    });
                }
            }
            Seen::Alive(operator, true) => self.logs.event(&FlowEvent::OperatorReady { operator }),
            Seen::Alive(operator, false) => self.logs.event(&FlowEvent::OperatorGone { operator }),
        }
    }

    fn status(&mut self, operator: String, status: TaskStatus) {
        if status.outcome == TaskOutcome::Running {
            return;
        }
        self.outcomes.push(status.outcome);
        self.logs.event(&FlowEvent::EpisodeEnded {
            operator,
            episode: status.episode_id,
            outcome: status.outcome.name().to_owned(),
            elapsed_s: status.elapsed_s,
            detail: status.detail.clone(),
        });
        let Some(count) = self.count else { return };
        if self.done.is_none() {
            return; // counted out already; the flow is stopping
        }
        self.logs.launcher(&format!(
            "episode {} ({}/{count}): {} after {:.1} s — {}",
            status.episode_id,
            self.outcomes.len(),
            status.outcome.name(),
            status.elapsed_s,
            status.detail
        ));
        if self.outcomes.len() as u64 >= count {
            if let Some(done) = self.done.take() {
                let _ = done.send(summary_of(&self.outcomes));
            }
        }
    }
}

/// Data keys of every output that carries `M`.
fn outputs_of<M: Message>(operators: &[PlannedOperator]) -> Vec<String> {
    operators
        .iter()
        .flat_map(|op| op.wiring.outputs.values())
        .filter(|o| o.r#type.as_deref() == Some(M::TYPE_NAME))
        .map(|o| o.key.clone())
        .collect()
}

/// Whether some operator of the flow reports episode outcomes (`--episodes` needs one).
pub fn reports_episodes(operators: &[PlannedOperator]) -> bool {
    !outputs_of::<TaskStatus>(operators).is_empty()
}

fn subscribe(
    session: &Session,
    key: &str,
    what: &'static str,
    on: impl Fn(String, &[u8]) + Send + Sync + 'static,
) -> Result<zenoh::pubsub::Subscriber<()>, WatchError> {
    session
        .declare_subscriber(key.to_owned())
        .callback(move |sample| {
            let operator = keys::parse_data(sample.key_expr().as_str())
                .map(|(_, operator, _)| operator.to_owned())
                .unwrap_or_default();
            on(operator, &sample.payload().to_bytes());
        })
        .wait()
        .map_err(|source| WatchError::Subscribe { what, source })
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
