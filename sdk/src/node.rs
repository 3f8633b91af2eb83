use std::sync::Arc;

use hitl_schemas::Message;
use serde::de::DeserializeOwned;
use zenoh::{liveliness::LivelinessToken, query::Queryable, Session, Wait};

use crate::{
    keys, parse_params,
    settle::Settle,
    shutdown::Shutdown,
    wiring::{InputWiring, Wiring},
    zenoh_config, Events, Input, NodeError, Output, RemoteClock,
};

/// One operator's membership of a flow: its Zenoh session, wiring, liveliness and shutdown flag.
///
/// Dropping the node closes the session, which withdraws the liveliness token: `hitl-flow ps`
/// and the launcher see the operator leave.
pub struct Node {
    wiring: Wiring,
    session: Session,
    shutdown: Arc<Shutdown>,
    /// The peers whose links have settled, for every event loop of this node (sdk/src/settle.rs).
    settle: Arc<Settle>,
    _alive: LivelinessToken,
    /// Answers `hitl/<flow>/@clock/<operator>` (see [`RemoteClock`]).
    _clock: Queryable<()>,
    _ports: Queryable<()>,
    params: crate::live_params::SharedParams,
    _params: Queryable<()>,
    /// Follows the flow's time and answers the barrier (`clock: sim` flows only).
    _flow_time: Option<crate::flow_time::Participant>,
}

impl Node {
    /// Joins the flow described by the environment the launcher set (see [`crate::wiring`]).
    /// Also starts logging and turns SIGINT/SIGTERM into a shutdown request.
    pub fn from_env() -> Result<Self, NodeError> {
        super::init_logging();
        Self::from_wiring(Wiring::from_env()?)
    }

    /// Joins a flow with an explicit wiring (tests, embedding).
    pub fn from_wiring(wiring: Wiring) -> Result<Self, NodeError> {
        super::memory::tune_allocator();
        crate::flow_time::check_env().map_err(NodeError::ClockWiring)?;
        let shutdown = Shutdown::on_signals()?;
        let config = zenoh_config::to_config(&wiring.zenoh)?;
        let session = zenoh::open(config).wait()?;
        let alive = session
            .liveliness()
            .declare_token(keys::alive(&wiring.flow, &wiring.operator))
            .wait()?;
        // Answered on Zenoh's thread, not the operator's loop: a busy loop must not make the
        // clock look farther off than it is.
        let clock = session
            .declare_queryable(keys::clock(&wiring.flow, &wiring.operator))
            .callback(|query| crate::remote_clock::answer(&query))
            .wait()?;
        let ports = serde_json::to_vec(&crate::ports::Ports::of(&wiring)).unwrap_or_default();
        let ports_key = keys::ports(&wiring.flow, &wiring.operator);
        let ports = session
            .declare_queryable(ports_key.clone())
            .callback(move |query| crate::ports::answer(&query, &ports_key, &ports))
            .wait()?;
        let params = Arc::new(std::sync::Mutex::new(crate::live_params::ParamsState {
            current: wiring.params.clone(),
            live: Vec::new(),
        }));
        let params_key = keys::control(&wiring.flow, &wiring.operator, keys::PARAM_GET);
        let answered = Arc::clone(&params);
        let params_queryable = session
            .declare_queryable(params_key.clone())
            .callback(move |query| crate::live_params::answer_get(&query, &params_key, &answered))
            .wait()?;
        let flow_time = crate::flow_time::get()
            .map(|flow| {
                crate::flow_time::Participant::join(
                    &session,
                    &wiring.flow,
                    &wiring.operator,
                    wiring.inputs.keys().cloned().collect(),
                    flow,
                )
            })
            .transpose()?;
        Ok(Node {
            _flow_time: flow_time,
            params,
            _params: params_queryable,
            wiring,
            session,
            shutdown,
            settle: Arc::default(),
            _alive: alive,
            _clock: clock,
            _ports: ports,
        })
    }

    /// The params as they are now and which may change, shared with a [`crate::LiveParams`].
    pub(crate) fn params_state(&self) -> crate::live_params::SharedParams {
        Arc::clone(&self.params)
    }

    /// The operator's id in the dataflow.
    pub fn name(&self) -> &str {
        &self.wiring.operator
    }

    pub fn flow(&self) -> &str {
        &self.wiring.flow
    }

    /// The operator's `params:`, strictly: unknown keys are errors.
    pub fn params<P: DeserializeOwned + schemars::JsonSchema>(&self) -> Result<P, NodeError> {
        Ok(parse_params(&self.wiring.params)?)
    }

    /// The input wired under `name`, typed. Errors if it is not wired or carries another type.
    /// An operator with one input reads it directly; one with several waits on all of them
    /// through [`Self::events`]. An operator's own ports are [`crate::In`] handles, opened with
    /// [`Self::input_for`]; a name is for what only the YAML knows.
    pub fn input<M: Message>(&self, name: &str) -> Result<Input<M>, NodeError> {
        Input::declare(self.events(), name, false)
    }

    /// A typed input that delivers every message from its first one on, for an operator that
    /// counts them (see [`Events::input_gapless`]).
    pub fn input_gapless<M: Message>(&self, name: &str) -> Result<Input<M>, NodeError> {
        Input::declare(self.events(), name, true)
    }

    /// A new event loop over this node's inputs, timers and control verbs (see [`Events`]).
    pub fn events<E: Send + 'static>(&self) -> Events<E> {
        Events::new(
            self.session.clone(),
            self.wiring.clone(),
            Arc::clone(&self.shutdown),
            Arc::clone(&self.settle),
        )
    }

    /// The operator that feeds input `name` (from its wired key), e.g. to follow its
    /// liveliness with [`Events::liveliness`].
    pub fn input_source(&self, name: &str) -> Option<&str> {
        let key = &self.wiring.inputs.get(name)?.key;
        keys::parse_data(key).map(|(_, operator, _)| operator)
    }

    /// Follows the clock of the operator that feeds input `name` (from its wired key), to
    /// judge the age of what it sends ([`crate::Freshness`]). Errors if `name` is not wired.
    pub fn sender_clock(&self, name: &str) -> Result<RemoteClock, NodeError> {
        let sender = self
            .input_source(name)
            .ok_or_else(|| NodeError::UnknownInput {
                operator: self.name().into(),
                name: name.into(),
                wired: list(self.wiring.inputs.keys()),
            })?;
        RemoteClock::follow(&self.session, self.flow(), sender, &self.shutdown).map_err(|source| {
            NodeError::Thread {
                what: "clock",
                source,
            }
        })
    }

    /// Everything the launcher wired: every input and output with its key and type (for an
    /// operator whose inputs the YAML chooses, such as the recorder).
    pub fn wiring(&self) -> &Wiring {
        &self.wiring
    }

    /// True if the dataflow wires an input called `name`. For an optional [`crate::In`] handle,
    /// [`Events::on_if_wired`] declares it and answers this in one.
    pub fn has_input(&self, name: &str) -> bool {
        self.wiring.inputs.contains_key(name)
    }

    /// The output `name`, typed. Errors if the operator does not declare it or it has another
    /// type. An operator's own ports are [`crate::Out`] handles, opened with
    /// [`Self::output_for`]; a name is for what only the YAML knows (the player's outputs).
    pub fn output<M: Message>(&self, name: &str) -> Result<Output<M>, NodeError> {
        let wiring = self
            .wiring
            .outputs
            .get(name)
            .ok_or_else(|| NodeError::UnknownOutput {
                operator: self.name().into(),
                name: name.into(),
                declared: list(self.wiring.outputs.keys()),
            })?;
        check_type::<M>(&self.wiring, name, wiring.r#type.as_deref())?;
        Output::declare(
            &self.session,
            self.name(),
            name,
            &wiring.key,
            Arc::clone(&self.shutdown),
        )
    }

    /// False once shutdown was requested (SIGINT, SIGTERM from the launcher, or [`Self::stop`]).
    pub fn is_running(&self) -> bool {
        !self.shutdown.is_requested()
    }

    /// A handle other threads of the operator can poll (and trip) instead of borrowing the node.
    pub fn running_flag(&self) -> RunningFlag {
        RunningFlag(Arc::clone(&self.shutdown))
    }

    /// Requests shutdown from inside the operator (e.g. a finite source that is done).
    pub fn stop(&self) {
        self.shutdown.trigger();
    }

    /// The shutdown flag itself, for the SDK's own waits.
    pub(crate) fn shutdown_flag(&self) -> Arc<Shutdown> {
        Arc::clone(&self.shutdown)
    }

    /// The Zenoh session, for what the SDK does not cover (queryables, raw keys).
    pub fn session(&self) -> &Session {
        &self.session
    }
}

/// The wiring of input `name`, checked to carry `M`.
pub(crate) fn wired_input<'a, M: Message>(
    wiring: &'a Wiring,
    name: &str,
) -> Result<&'a InputWiring, NodeError> {
    let input = wiring
        .inputs
        .get(name)
        .ok_or_else(|| NodeError::UnknownInput {
            operator: wiring.operator.clone(),
            name: name.into(),
            wired: list(wiring.inputs.keys()),
        })?;
    check_type::<M>(wiring, name, input.r#type.as_deref())?;
    Ok(input)
}

fn check_type<M: Message>(
    wiring: &Wiring,
    port: &str,
    wired: Option<&str>,
) -> Result<(), NodeError> {
    match wired {
        Some(wired) if wired != M::TYPE_NAME => Err(NodeError::TypeMismatch {
            operator: wiring.operator.clone(),
            port: port.into(),
            wired: wired.into(),
            used: M::TYPE_NAME,
        }),
        _ => Ok(()),
    }
}

/// Whether the operator is still running, shareable across threads (see [`Node::running_flag`]).
#[derive(Clone)]
pub struct RunningFlag(Arc<Shutdown>);

impl RunningFlag {
    pub fn is_running(&self) -> bool {
        !self.0.is_requested()
    }

    /// Requests shutdown of the whole operator (and wakes its event loops).
    pub fn stop(&self) {
        self.0.trigger();
    }

    /// Sleeps for `duration`, or less if the operator is asked to stop meanwhile (a retry's
    /// wait must not hold up a Ctrl-C). True when the operator is still running.
    pub fn sleep(&self, duration: std::time::Duration) -> bool {
        self.0.sleep(duration)
    }
}

fn list<'a>(names: impl Iterator<Item = &'a String>) -> String {
    let names: Vec<&str> = names.map(String::as_str).collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}
