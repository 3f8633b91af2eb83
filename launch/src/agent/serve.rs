//! `hitl-flow agent`: announce this machine by name, answer `info`, run the flows' operators
//! that the owning GCS asks for, and stop them in order — on request, when the owner is gone,
//! or when the agent itself is stopped.

use std::{collections::BTreeMap, path::PathBuf, time::Duration};

use tokio::sync::mpsc;
use zenoh::{query::Query, Session, Wait};

use hitl_sdk::{keys, zenoh_config, BuiltinKind};

use super::{
    admit::{Admission, Grounds},
    allow::Allowed,
    flow::{self, Command, FlowRun},
    owners::Owners,
    place::{is_plain_name, place, Site},
};
use crate::{
    host,
    remote::protocol::{
        Answer, CheckRequest, FlowInfo, Info, LogLine, StartRequest, StopRequest, PROTOCOL, VERSION,
    },
    security::{self, Identity, Secured, SecurityError},
    supervise::{LogFiles, Logs, Pids},
};

/// How the agent is started.
#[derive(Debug, Clone)]
pub struct AgentOptions {
    pub name: String,
    /// Endpoints a GCS may connect to.
    pub listen: Vec<String>,
    /// Endpoints to connect to (a GCS's router, a site router).
    pub connect: Vec<String>,
    /// Loopback port of the agent's session, which its operators and local tools use.
    pub port: u16,
    /// Where operators run and relative paths resolve.
    pub root: PathBuf,
    /// Where each flow's log files go (`<log_root>/<flow>/<run>/<operator>.log`).
    pub log_root: PathBuf,
    /// The `hitl-flow` executable that runs built-in kinds.
    pub exe: PathBuf,
    /// A secured agent: its certificate (whose name must be `name`) and the ground stations'
    /// certificate names that may run flows here (docs/security.md).
    pub security: Option<(Identity, Vec<String>)>,
    /// What `run:` operators may start here, besides the built-in kinds.
    pub allowed: Allowed,
}

/// Why the agent could not start.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("agent name '{0}' cannot be a key chunk: use letters, digits, '_', '-' and '.'")]
    BadName(String),
    #[error("127.0.0.1:{0} is taken (another agent, or an `up`, on this machine?); choose another --port")]
    PortTaken(u16),
    #[error("cannot open the agent's Zenoh session: {0}")]
    Zenoh(zenoh::Error),
    #[error("cannot start the agent's runtime: {0}")]
    Runtime(std::io::Error),
    #[error(transparent)]
    Security(#[from] SecurityError),
    #[error("--tls needs --allow-gcs NAME: the certificate names of the ground stations that may run flows on this agent")]
    NoGrounds,
}

struct Running {
    owner: String,
    /// The ground station that started it, on a secured agent: only it may stop it.
    ground: Option<String>,
    commands: mpsc::Sender<Command>,
    pids: Pids,
}

/// Serves until Ctrl-C or SIGTERM, then stops every flow's operators in order. Call it from
/// the thread that lives as long as the agent (the main thread): it runs the operators'
/// supervisors on a current-thread runtime there, since their parent-death signal is tied to
/// the thread that started them; the Zenoh session is opened and closed outside that runtime,
/// as Zenoh requires.
pub fn serve(options: AgentOptions, kinds: Vec<BuiltinKind>) -> Result<(), AgentError> {
    if !keys::is_valid_name(&options.name) {
        return Err(AgentError::BadName(options.name));
    }
    if !host::port_is_free(options.port) {
        return Err(AgentError::PortTaken(options.port));
    }
    let mut config = super::config::agent(options.port, &options.listen, &options.connect);
    if let Some((identity, grounds)) = &options.security {
        if identity.name != options.name {
            return Err(SecurityError::NotThisAgent {
                found: identity.name.clone(),
                name: options.name,
            }
            .into());
        }
        if grounds.is_empty() {
            return Err(AgentError::NoGrounds);
        }
        let rules = security::agent_rules(&options.name, grounds);
        Secured {
            identity: identity.clone(),
            access_control: rules,
        }
        .apply(&mut config)?;
    }
    let config = zenoh_config::to_config(&config).map_err(AgentError::Zenoh)?;
    let session = zenoh::open(config).wait().map_err(AgentError::Zenoh)?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(AgentError::Runtime)?;
    let served = runtime.block_on(serve_on(&session, options, kinds));
    drop(runtime);
    drop(session);
    served
}

async fn serve_on(
    session: &Session,
    options: AgentOptions,
    kinds: Vec<BuiltinKind>,
) -> Result<(), AgentError> {
    let session = session.clone();
    let name = options.name.clone();
    let _token = session
        .liveliness()
        .declare_token(keys::agent(&name))
        .await
        .map_err(AgentError::Zenoh)?;
    let queryable = |verb: &str| session.declare_queryable(keys::agent_verb(&name, verb));
    let info_q = queryable(keys::AGENT_INFO)
        .await
        .map_err(AgentError::Zenoh)?;
    let start_q = queryable(keys::AGENT_START)
        .await
        .map_err(AgentError::Zenoh)?;
    let stop_q = queryable(keys::AGENT_STOP)
        .await
        .map_err(AgentError::Zenoh)?;
    let check_q = queryable(keys::AGENT_CHECK)
        .await
        .map_err(AgentError::Zenoh)?;
    // Before any request is served: the owner tokens it is judged by.
    let owners = Owners::follow(&session).await.map_err(AgentError::Zenoh)?;
    let grounds = options.security.as_ref().map(|(identity, names)| Grounds {
        ca: identity.ca.clone(),
        names: names.clone(),
    });
    let mut admission = Admission::new(grounds, owners);
    let me = Logs::new(&[]);
    let site = Site {
        agent: name.clone(),
        root: options.root.clone(),
        exe: options.exe.clone(),
        local_endpoint: format!("tcp/127.0.0.1:{}", options.port),
        identity: options
            .security
            .as_ref()
            .map(|(identity, _)| identity.clone()),
        allowed: options.allowed.clone(),
        log_root: options.log_root.clone(),
    };
    // Listen before saying so: a caller that waits for this line may stop the agent at once.
    let mut interrupts = crate::supervise::Interrupts::listen();
    me.launcher(&format!(
        "agent '{name}' (protocol {PROTOCOL}, hitl-flow {VERSION}) on 127.0.0.1:{}{}{}; operators \
         run in {}, logs in {}; it runs {}",
        options.port,
        describe(" listening on ", &options.listen),
        describe(", connecting to ", &options.connect),
        options.root.display(),
        options.log_root.display(),
        options.allowed.describe()
    ));
    let mut flows: BTreeMap<String, Running> = BTreeMap::new();
    let (ended_tx, mut ended) = mpsc::channel::<String>(16);
    loop {
        tokio::select! {
            () = interrupts.recv() => break,
            Ok(query) = info_q.recv_async() => {
                let info = info(&options, &kinds, &flows);
                answer_json(&query, &info).await;
            }
            Ok(query) = start_q.recv_async() => {
                let result = start(&query, &mut admission, &session, &site, &kinds, &options, &flows, &ended_tx).await;
                let answer = match result {
                    Ok((flow, running, message)) => {
                        me.launcher(&format!("flow '{flow}': {message}"));
                        flows.insert(flow, running);
                        Answer { ok: true, message }
                    }
                    Err(message) => {
                        me.launcher(&format!("refused a start: {message}"));
                        Answer { ok: false, message }
                    }
                };
                answer_json(&query, &answer).await;
            }
            Ok(query) = stop_q.recv_async() => {
                let answer = match stop(&query, &mut admission, &name, &flows).await {
                    Ok(message) => Answer { ok: true, message },
                    Err(message) => {
                        me.launcher(&format!("refused a stop: {message}"));
                        Answer { ok: false, message }
                    }
                };
                answer_json(&query, &answer).await;
            }
            Ok(query) = check_q.recv_async() => {
                let answer = match check(&query, &site, &kinds, &options) {
                    Ok(message) => Answer { ok: true, message },
                    Err(message) => Answer { ok: false, message },
                };
                answer_json(&query, &answer).await;
            }
            Some(flow) = ended.recv() => {
                flows.remove(&flow);
            }
        }
    }
    if !flows.is_empty() {
        me.launcher(&format!(
            "agent '{name}' stopping: stopping the operators of {} in order",
            flows.keys().cloned().collect::<Vec<_>>().join(", ")
        ));
    }
    for running in flows.values() {
        let failure = Some(format!("stopped: agent '{name}' is shutting down"));
        let _ = running.commands.send(Command::StopAll { failure }).await;
    }
    while !flows.is_empty() {
        match ended.recv().await {
            Some(flow) => {
                flows.remove(&flow);
            }
            None => break,
        }
    }
    me.launcher(&format!("agent '{name}' stopped"));
    Ok(())
}

fn describe(what: &str, endpoints: &[String]) -> String {
    if endpoints.is_empty() {
        String::new()
    } else {
        format!("{what}{}", endpoints.join(", "))
    }
}

fn info(options: &AgentOptions, kinds: &[BuiltinKind], flows: &BTreeMap<String, Running>) -> Info {
    Info {
        protocol: PROTOCOL,
        version: VERSION.into(),
        agent: options.name.clone(),
        host: host::hostname(),
        pid: std::process::id(),
        root: options.root.display().to_string(),
        kinds: kinds.iter().map(|k| k.kind.to_owned()).collect(),
        flows: flows
            .iter()
            .map(|(flow, running)| FlowInfo {
                flow: flow.clone(),
                owner: running.owner.clone(),
                operators: running
                    .pids
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .clone(),
            })
            .collect(),
    }
}

async fn answer_json(query: &Query, value: &impl serde::Serialize) {
    if let Ok(bytes) = serde_json::to_vec(value) {
        let _ = query.reply(query.key_expr().clone(), bytes).await;
    }
}

/// The request's payload, if it speaks this agent's protocol.
fn parse<T: serde::de::DeserializeOwned>(
    query: &Query,
    agent: &str,
    verb: &str,
) -> Result<T, String> {
    let bytes = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let value: serde_json::Value = serde_json::from_slice(&bytes)
        .map_err(|e| format!("agent '{agent}': a {verb} request that is not JSON ({e})"))?;
    let theirs = value.get("protocol").and_then(serde_json::Value::as_u64);
    if theirs != Some(u64::from(PROTOCOL)) {
        let version = value
            .get("version")
            .and_then(serde_json::Value::as_str)
            .unwrap_or("unknown");
        return Err(format!(
            "agent '{agent}' speaks protocol {PROTOCOL} (hitl-flow {VERSION}); this up speaks \
             protocol {} (hitl-flow {version}): install the same hitl-flow on both machines",
            theirs.map_or_else(|| "none".to_owned(), |p| p.to_string())
        ));
    }
    serde_json::from_value(value)
        .map_err(|e| format!("agent '{agent}': not a valid {verb} request ({e})"))
}

#[allow(
    clippy::too_many_arguments,
    reason = "the agent's state, borrowed for one request"
)]
async fn start(
    query: &Query,
    admission: &mut Admission,
    session: &Session,
    site: &Site,
    kinds: &[BuiltinKind],
    options: &AgentOptions,
    flows: &BTreeMap<String, Running>,
    ended: &mpsc::Sender<String>,
) -> Result<(String, Running, String), String> {
    let agent = &site.agent;
    let request: StartRequest = parse(query, agent, "start")?;
    let flow = plain_flow(agent, &request.flow)?;
    let payload = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let attachment = query.attachment().map(|a| a.to_bytes().into_owned());
    let (sender, ground) = admission.admit(agent, &request, &payload, attachment.as_deref())?;
    if let Some(running) = flows.get(&flow) {
        return Err(format!(
            "flow '{flow}' already runs on agent '{agent}' for `up` {}; one flow has one owner",
            running.owner
        ));
    }
    let mut errors = Vec::new();
    let mut planned = Vec::new();
    let shipped = options.log_root.join(&flow).join("shipped");
    for op in &request.operators {
        match place(op, kinds, site, &shipped) {
            Ok(p) => planned.push(p),
            Err(e) => errors.push(e),
        }
    }
    if !errors.is_empty() {
        return Err(errors.join("; "));
    }
    let names: Vec<String> = planned.iter().map(|op| op.id.clone()).collect();
    let logs = flow_logs(session, agent, &flow, &names, &options.log_root).await;
    let hold = flow::failsafe_hold(&planned);
    let (commands, receiver) = mpsc::channel(16);
    let pids = Pids::default();
    let run = FlowRun {
        agent: agent.clone(),
        flow: flow.clone(),
        owner: request.owner.clone(),
        operators: planned,
        grace: Duration::from_millis(request.grace_ms),
        hold,
        logs,
        session: session.clone(),
        pids: pids.clone(),
    };
    let ended = ended.clone();
    let name = flow.clone();
    tokio::spawn(async move {
        flow::run(run, receiver).await;
        let _ = ended.send(name).await;
    });
    let message = format!(
        "starting {} for {sender} (failsafe hold {:.1} s)",
        names.join(", "),
        hold.as_secs_f64()
    );
    Ok((
        flow,
        Running {
            owner: request.owner,
            ground,
            commands,
            pids,
        },
        message,
    ))
}

/// The flow's name, which names directories here (logs, shipped files): from the network, it
/// must not lead out of them.
fn plain_flow(agent: &str, flow: &str) -> Result<String, String> {
    match is_plain_name(flow) {
        true => Ok(flow.to_owned()),
        false => Err(format!(
            "agent '{agent}' refuses flow name '{flow}': letters, digits, '_', '-' and '.' only"
        )),
    }
}

/// Places each operator of a check request as a start would, and reports what would refuse
/// them; its shipped files go to a scratch directory, removed after.
fn check(
    query: &Query,
    site: &Site,
    kinds: &[BuiltinKind],
    options: &AgentOptions,
) -> Result<String, String> {
    let request: CheckRequest = parse(query, &site.agent, "check")?;
    plain_flow(&site.agent, &request.flow)?;
    let scratch = options
        .log_root
        .join(&request.flow)
        .join(format!("check-{}", std::process::id()));
    let errors: Vec<String> = request
        .operators
        .iter()
        .filter_map(|op| place(op, kinds, site, &scratch).err())
        .collect();
    let _ = std::fs::remove_dir_all(&scratch);
    if errors.is_empty() {
        Ok(format!(
            "{} can run on agent '{}' (root {})",
            request
                .operators
                .iter()
                .map(|op| op.id.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            site.agent,
            site.root.display()
        ))
    } else {
        Err(errors.join("; "))
    }
}

async fn stop(
    query: &Query,
    admission: &mut Admission,
    agent: &str,
    flows: &BTreeMap<String, Running>,
) -> Result<String, String> {
    let request: StopRequest = parse(query, agent, "stop")?;
    let Some(running) = flows.get(&request.flow) else {
        return Err(format!(
            "flow '{}' does not run on agent '{agent}'",
            request.flow
        ));
    };
    if running.owner != request.owner {
        return Err(format!(
            "agent '{agent}' refuses to stop flow '{}' for '{}': it runs for `up` {}",
            request.flow, request.owner, running.owner
        ));
    }
    let payload = query
        .payload()
        .map(|p| p.to_bytes().into_owned())
        .unwrap_or_default();
    let attachment = query.attachment().map(|a| a.to_bytes().into_owned());
    admission.admit_stop(
        agent,
        &request,
        running.ground.as_deref(),
        &payload,
        attachment.as_deref(),
    )?;
    let (command, what) = match request.operator {
        Some(op) => (Command::StopOne(op.clone()), format!("stopping '{op}'")),
        None => (
            Command::StopAll { failure: None },
            "stopping all in order".to_owned(),
        ),
    };
    running
        .commands
        .send(command)
        .await
        .map_err(|_| format!("flow '{}' is ending on agent '{agent}'", request.flow))?;
    Ok(what)
}

/// The flow's logs on this machine: every line to its file under `log_root` and to the GCS.
async fn flow_logs(
    session: &Session,
    agent: &str,
    flow: &str,
    names: &[String],
    log_root: &std::path::Path,
) -> Logs {
    let mut logs = Logs::new(names);
    match LogFiles::create(log_root, flow) {
        Ok(files) => {
            let dir = files.dir().display().to_string();
            logs = logs.with_files(files);
            logs.launcher(&format!("logs of flow '{flow}' in {dir}"));
        }
        Err(e) => logs.launcher(&format!(
            "cannot keep log files of flow '{flow}' in {}: {e}; sending them to the GCS only",
            log_root.display()
        )),
    }
    match session
        .declare_publisher(keys::agent_log(agent, flow))
        .await
    {
        Ok(publisher) => logs.with_forward(move |name, line| {
            let line = LogLine {
                name: name.to_owned(),
                line: line.to_owned(),
            };
            if let Ok(bytes) = serde_json::to_vec(&line) {
                let _ = zenoh::Wait::wait(publisher.put(bytes));
            }
        }),
        Err(_) => logs,
    }
}
