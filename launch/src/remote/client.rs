//! The GCS's side of placement: find a machine's agent by name, have it start that machine's
//! operators, follow each of them like a local one (its end, its log lines, prefixed with the
//! agent), and stop it in the flow's order. The agent supervises; `up` only follows.

use std::{
    collections::BTreeMap,
    sync::{Arc, Mutex},
    time::{Duration, Instant},
};

use tokio::sync::{mpsc, watch};
use zenoh::{liveliness::LivelinessToken, pubsub::Subscriber, sample::SampleKind, Session};

use hitl_sdk::{
    keys,
    wiring::{DATAFLOW_ENV_VAR, FLOW_PARAMS_ENV_VAR},
    BuiltinKind,
};

use super::{
    protocol::{
        Answer, CheckRequest, Ending, How, Info, LogLine, RemoteExec, RemoteOperator, StartRequest,
        StopRequest, PROTOCOL, VERSION,
    },
    ship,
};
use crate::{
    agent::declare_owner,
    security::{proof, Identity},
    spec::{Exec, OperatorSpec, PlannedOperator},
    supervise::{Ended, Event, Logs, LAUNCHER},
};

/// Beyond `--grace`, how long an agent may take to confirm that an operator stopped.
const STOP_MARGIN: Duration = Duration::from_secs(3);
/// How long an agent that answered `info` a moment ago may leave a start unanswered before it
/// is taken for dead or cut off. It judges who asks at once (launch/src/agent/admit.rs), so
/// this is only its own work: writing the shipped files, starting the processes.
const DEAD_AGENT: Duration = Duration::from_secs(10);
/// How long a stop request may take to be acknowledged.
const STOP_TIMEOUT: Duration = Duration::from_secs(3);

/// Operator id → the agent that runs it.
pub type Remotes = BTreeMap<String, Arc<Remote>>;

/// One machine's agent, serving one flow for this `up`.
pub struct Remote {
    pub agent: String,
    pub machine: String,
    flow: String,
    owner: String,
    session: Session,
    /// This ground station's identity in a secured flow: it signs the start.
    identity: Option<Identity>,
    /// The flow's owner token, on the session the requests leave from, so that it reaches the
    /// agent before they do (launch/src/agent/owners.rs).
    _owner_token: LivelinessToken,
    /// How each operator ended, as the agent reports it; taken by its follower.
    endings: Mutex<BTreeMap<String, mpsc::Receiver<How>>>,
    _subscribers: Vec<Subscriber<()>>,
}

impl Remote {
    /// Asks for agent `agent` until it answers or `wait` has passed.
    pub async fn find(session: &Session, agent: &str, wait: Duration) -> Option<Info> {
        let deadline = Instant::now() + wait;
        while Instant::now() < deadline {
            let asked = Instant::now();
            let answer = ask(
                session,
                &keys::agent_verb(agent, keys::AGENT_INFO),
                None,
                Duration::from_millis(500),
            )
            .await;
            if let Some(info) = answer.and_then(|bytes| serde_json::from_slice::<Info>(&bytes).ok())
            {
                return Some(info);
            }
            // No answer yet (the link may still be coming up): ask again, at most twice a second.
            let next = asked + Duration::from_millis(500);
            tokio::time::sleep_until(next.into()).await;
        }
        None
    }

    /// Listens to the agent's reports on `flow` (log lines into `logs`, each operator's end)
    /// before anything is started, so nothing it says is missed, and holds `flow`'s owner
    /// token `owner` on `session`. `identity`: the ground station's, in a secured flow.
    #[allow(
        clippy::too_many_arguments,
        reason = "one call per machine, every field named"
    )]
    pub async fn connect(
        session: &Session,
        agent: &str,
        machine: &str,
        flow: &str,
        owner: &str,
        identity: Option<&Identity>,
        operators: &[String],
        logs: &Logs,
    ) -> Result<Remote, zenoh::Error> {
        let owner_token = declare_owner(session, flow, owner).await?;
        let mut senders = BTreeMap::new();
        let mut endings = BTreeMap::new();
        for id in operators {
            let (tx, rx) = mpsc::channel(8);
            senders.insert(id.clone(), tx);
            endings.insert(id.clone(), rx);
        }
        let events = session
            .declare_subscriber(keys::agent_event(agent, flow))
            .callback(move |sample| {
                if let Ok(ending) = serde_json::from_slice::<Ending>(&sample.payload().to_bytes()) {
                    if let Some(tx) = senders.get(&ending.operator) {
                        let _ = tx.try_send(ending.how);
                    }
                }
            })
            .await?;
        let (logs, prefix) = (logs.clone(), agent.to_owned());
        let lines = session
            .declare_subscriber(keys::agent_log(agent, flow))
            .callback(move |sample| {
                if let Ok(LogLine { name, line }) =
                    serde_json::from_slice(&sample.payload().to_bytes())
                {
                    if name == LAUNCHER {
                        logs.operator(&prefix, &line);
                    } else {
                        logs.operator(&format!("{prefix}/{name}"), &line);
                    }
                }
            })
            .await?;
        Ok(Remote {
            agent: agent.to_owned(),
            machine: machine.to_owned(),
            flow: flow.to_owned(),
            owner: owner.to_owned(),
            session: session.clone(),
            identity: identity.cloned(),
            _owner_token: owner_token,
            endings: Mutex::new(endings),
            _subscribers: vec![events, lines],
        })
    }

    /// Has the agent start `operators` (dependency order, producers first), the request signed
    /// in a secured flow; its refusal as the error.
    pub async fn start(
        &self,
        operators: Vec<RemoteOperator>,
        grace: Duration,
    ) -> Result<String, String> {
        let request = StartRequest {
            protocol: PROTOCOL,
            version: VERSION.into(),
            flow: self.flow.clone(),
            owner: self.owner.clone(),
            nonce: proof::nonce(),
            grace_ms: u64::try_from(grace.as_millis()).unwrap_or(u64::MAX),
            operators,
        };
        let payload = serde_json::to_vec(&request).map_err(|e| e.to_string())?;
        self.request(keys::AGENT_START, &payload, DEAD_AGENT).await
    }

    /// Has the agent stop one operator, or all of this flow's.
    pub async fn stop(&self, operator: Option<&str>) -> Result<String, String> {
        let request = StopRequest {
            protocol: PROTOCOL,
            flow: self.flow.clone(),
            owner: self.owner.clone(),
            operator: operator.map(str::to_owned),
            nonce: proof::nonce(),
        };
        let payload = serde_json::to_vec(&request).map_err(|e| e.to_string())?;
        self.request(keys::AGENT_STOP, &payload, STOP_TIMEOUT).await
    }

    /// The proof of a `verb` request `payload` to this agent, in a secured flow.
    fn proof(&self, verb: &str, payload: &[u8]) -> Result<Option<Vec<u8>>, String> {
        let Some(identity) = &self.identity else {
            return Ok(None);
        };
        let proof = proof::sign(identity, verb, &self.agent, payload)
            .map_err(|e| format!("cannot sign the {verb} request: {e}"))?;
        serde_json::to_vec(&proof)
            .map(Some)
            .map_err(|e| e.to_string())
    }

    /// Sends a `verb` request, signed in a secured flow; the agent's answer, or its refusal
    /// as the error. `timeout` is for an agent that died or was cut off.
    async fn request(
        &self,
        verb: &str,
        payload: &[u8],
        timeout: Duration,
    ) -> Result<String, String> {
        let attachment = self.proof(verb, payload)?;
        let key = keys::agent_verb(&self.agent, verb);
        let Some(bytes) = ask_with(&self.session, &key, Some(payload), attachment, timeout).await
        else {
            return Err(format!(
                "agent '{}' (machine '{}') did not answer its {verb} request within {timeout:?}: \
                 it died or the link to it was cut",
                self.agent, self.machine
            ));
        };
        answered(&bytes, &self.agent)
    }

    fn ended(&self, how: Option<How>) -> Ended {
        match how {
            Some(How::Finished) => Ended::Finished,
            Some(How::Stopped) => Ended::Stopped,
            Some(How::Failed(reason)) => {
                Ended::Failed(format!("{reason} (on agent '{}')", self.agent))
            }
            None => Ended::Failed(format!("was lost with agent '{}'", self.agent)),
        }
    }
}

/// The first reply's payload to a query on `key`, if one comes within `timeout`.
async fn ask(
    session: &Session,
    key: &str,
    payload: Option<&[u8]>,
    timeout: Duration,
) -> Option<Vec<u8>> {
    ask_with(session, key, payload, None, timeout).await
}

/// [`ask`] with an attachment.
async fn ask_with(
    session: &Session,
    key: &str,
    payload: Option<&[u8]>,
    attachment: Option<Vec<u8>>,
    timeout: Duration,
) -> Option<Vec<u8>> {
    // No consolidation: the first reply is handed over as it arrives (Zenoh's default for such
    // a key keeps replies until every route has finished).
    let mut get = session
        .get(key)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(timeout);
    if let Some(payload) = payload {
        get = get.payload(payload.to_vec());
    }
    if let Some(attachment) = attachment {
        get = get.attachment(attachment);
    }
    let replies = get.await.ok()?;
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            return Some(sample.payload().to_bytes().into_owned());
        }
    }
    None
}

/// Asks agent `agent` whether `operators` of `flow` could run there (`hitl-flow check`):
/// `Ok` its summary, `Err` what refuses them, `None` when it did not answer within `timeout`.
pub async fn check_on(
    session: &Session,
    agent: &str,
    flow: &str,
    operators: Vec<RemoteOperator>,
    timeout: Duration,
) -> Option<Result<String, String>> {
    let request = CheckRequest {
        protocol: PROTOCOL,
        version: VERSION.into(),
        flow: flow.to_owned(),
        operators,
    };
    let payload = serde_json::to_vec(&request).unwrap_or_default();
    let key = keys::agent_verb(agent, keys::AGENT_CHECK);
    let bytes = ask(session, &key, Some(&payload), timeout).await?;
    Some(answered(&bytes, agent))
}

/// An agent's [`Answer`]: its message, as `Err` when it refused.
fn answered(bytes: &[u8], agent: &str) -> Result<String, String> {
    match serde_json::from_slice::<Answer>(bytes) {
        Ok(Answer { ok: true, message }) => Ok(message),
        Ok(Answer { ok: false, message }) => Err(message),
        Err(e) => Err(format!(
            "agent '{agent}' answered what this hitl-flow cannot read ({e})"
        )),
    }
}

/// The operator as the flow file says, for its machine's agent to resolve there, with the
/// files that travel with it read relative to `base` (the flow file's directory).
pub fn remote_operator(
    spec: &OperatorSpec,
    planned: &PlannedOperator,
    kinds: &[BuiltinKind],
    base: &std::path::Path,
) -> Result<RemoteOperator, String> {
    let mut env = planned.env.clone();
    // The flow file is on this machine, not there.
    env.remove(DATAFLOW_ENV_VAR);
    env.remove(FLOW_PARAMS_ENV_VAR);
    let files = match &spec.exec {
        Exec::Builtin(kind) => match kinds.iter().find(|k| k.kind == kind) {
            Some(kind) => ship::pack(&planned.id, kind, &planned.wiring.params, base)?,
            None => BTreeMap::new(),
        },
        Exec::Run(_) => BTreeMap::new(),
    };
    Ok(RemoteOperator {
        id: planned.id.clone(),
        exec: match &spec.exec {
            Exec::Builtin(kind) => RemoteExec::Builtin(kind.clone()),
            Exec::Run(words) => RemoteExec::Run(words.clone()),
        },
        env,
        wiring: planned.wiring.clone(),
        restart: planned.restart.into(),
        critical: planned.critical,
        realtime: planned.realtime,
        files,
    })
}

/// Waits until every operator in `operators` of `flow` has its liveliness token on the
/// network; the ones still missing after `within` as the error.
pub async fn wait_alive(
    session: &Session,
    flow: &str,
    operators: &[String],
    within: Duration,
) -> Result<(), Vec<String>> {
    let (tx, mut alive) = mpsc::channel::<String>(64);
    let subscriber = session
        .liveliness()
        .declare_subscriber(keys::all_alive(flow))
        .history(true)
        .callback(move |sample| {
            if sample.kind() == SampleKind::Put {
                if let Some((_, op)) = keys::parse_alive(sample.key_expr().as_str()) {
                    let _ = tx.try_send(op.to_owned());
                }
            }
        })
        .await;
    let mut missing: Vec<String> = operators.to_vec();
    if subscriber.is_err() {
        return Err(missing);
    }
    let deadline = tokio::time::sleep(within);
    tokio::pin!(deadline);
    while !missing.is_empty() {
        tokio::select! {
            () = &mut deadline => return Err(missing),
            op = alive.recv() => match op {
                Some(op) => missing.retain(|m| *m != op),
                None => return Err(missing),
            },
        }
    }
    Ok(())
}

/// Follows one remote operator until it ends, or stops it through its agent when told.
pub(crate) async fn follow(
    op: PlannedOperator,
    remote: Arc<Remote>,
    grace: Duration,
    mut stop: watch::Receiver<bool>,
    events: mpsc::Sender<Event>,
) {
    let report = |ended| Event {
        id: op.id.clone(),
        ended,
        critical: op.critical,
    };
    let taken = remote
        .endings
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .remove(&op.id);
    let Some(mut endings) = taken else {
        let _ = events
            .send(report(Ended::Failed(format!(
                "is not run by agent '{}'",
                remote.agent
            ))))
            .await;
        return;
    };
    let ended = tokio::select! {
        how = endings.recv() => remote.ended(how),
        _ = stop.changed() => match remote.stop(Some(&op.id)).await {
            Err(error) => Ended::Failed(format!("could not be stopped: {error}")),
            Ok(_) => match tokio::time::timeout(grace + STOP_MARGIN, endings.recv()).await {
                Ok(how) => remote.ended(how),
                Err(_) => Ended::Failed(format!(
                    "was not confirmed stopped by agent '{}' within {:?}",
                    remote.agent,
                    grace + STOP_MARGIN
                )),
            },
        },
    };
    let _ = events.send(report(ended)).await;
}
