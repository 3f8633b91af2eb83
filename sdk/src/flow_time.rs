//! Flow time: with `clock: sim` in the dataflow, every operator's clock is the flow's, which the
//! vehicle simulator advances in fixed steps, and the next step begins only once every operator
//! has handled everything stamped up to the last one (a lock-step barrier, as PX4's SITL
//! lockstep). Without it (`clock: wall`, the default) flow time is the wall clock and nothing
//! here runs.
//!
//! The pieces: the launcher writes a [`ClockWiring`] into [`ENV_VAR`]; [`now_ns`](crate::now_ns),
//! [`now`](crate::now), every [`crate::Events`] timer and [`crate::Rate`] read the flow's time;
//! each operator's SDK answers the barrier's question ("have you handled everything up to t?",
//! [`participant`]) from its event loops ([`activity`]) and its message counts ([`counts`]);
//! the master ([`Master`]) publishes each step's time and asks until the answers show a flow at
//! rest ([`barrier`]).

mod activity;
mod barrier;
mod busy;
mod counts;
mod master;
mod participant;

use std::{
    collections::BTreeMap,
    sync::{
        atomic::{AtomicU64, AtomicUsize, Ordering},
        Arc, Mutex, OnceLock, Weak,
    },
    time::{Duration, Instant},
};

use serde::{Deserialize, Serialize};

pub(crate) use activity::{Activity, LoopActivity};
pub use barrier::{StepReport, Verdict, Waves};
pub use busy::{busy, Busy};
pub(crate) use counts::ReceiveCount;
pub use master::{Master, Pace};
pub(crate) use participant::Participant;

/// Environment variable that carries a [`ClockWiring`] as JSON; absent in a `clock: wall` flow.
pub const ENV_VAR: &str = "HITL_CLOCK";

/// What the launcher tells every operator of a `clock: sim` flow.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ClockWiring {
    /// The operator that advances the clock (the vehicle simulator).
    pub master: String,
    /// Flow time at the start, ns since the Unix epoch: the launcher's wall clock when it
    /// planned the flow, so that stamps read as dates and every operator starts at the same time.
    pub start_ns: u64,
    /// Every operator of the flow: the barrier waits for each one.
    pub participants: Vec<String>,
    /// Per data key, how many of the flow's inputs receive what is published on it: one message
    /// sent there is that many deliveries for the barrier to see arrive.
    pub fanout: BTreeMap<String, u32>,
}

impl ClockWiring {
    fn from_env() -> Option<Result<ClockWiring, serde_json::Error>> {
        let text = std::env::var(ENV_VAR).ok()?;
        Some(serde_json::from_str(&text))
    }
}

/// The flow's clock in a process of a `clock: sim` flow.
pub(crate) struct FlowTime {
    pub(crate) wiring: ClockWiring,
    now_ns: AtomicU64,
    /// The monotonic instant that stands for `wiring.start_ns`.
    start: Instant,
    pub(crate) sent: counts::SentCounts,
    loops: Mutex<Vec<Weak<dyn LoopActivity>>>,
    /// The inputs this process has subscribed to so far, by name.
    subscribed: Mutex<std::collections::BTreeSet<String>>,
    /// Tells the master this process has gone idle (set once the node has joined).
    pusher: OnceLock<participant::Pusher>,
    /// Live [`Busy`]s: work on the operator's own threads whose result its loop will send.
    busy: AtomicUsize,
}

static FLOW: OnceLock<Option<Arc<FlowTime>>> = OnceLock::new();

/// The process's flow clock; `None` in wall time. Read from the environment once.
pub(crate) fn get() -> Option<&'static Arc<FlowTime>> {
    FLOW.get_or_init(|| match ClockWiring::from_env() {
        None => None,
        Some(Ok(wiring)) => Some(Arc::new(FlowTime::new(wiring))),
        Some(Err(error)) => {
            // Checked before: `Node::from_wiring` refuses to start with a bad document.
            tracing::error!("{ENV_VAR} is not a valid clock document: {error}");
            None
        }
    })
    .as_ref()
}

/// Whether [`ENV_VAR`] holds a usable document (or none at all): a node refuses to start in a
/// half-configured clock.
pub(crate) fn check_env() -> Result<(), serde_json::Error> {
    match ClockWiring::from_env() {
        Some(Err(error)) => Err(error),
        _ => Ok(()),
    }
}

/// Whether this process runs on flow time set by a simulator (`clock: sim`).
pub fn is_sim() -> bool {
    get().is_some()
}

impl FlowTime {
    fn new(wiring: ClockWiring) -> FlowTime {
        FlowTime {
            now_ns: AtomicU64::new(wiring.start_ns),
            start: Instant::now(),
            sent: counts::SentCounts::new(&wiring.fanout),
            loops: Mutex::new(Vec::new()),
            subscribed: Mutex::default(),
            pusher: OnceLock::new(),
            busy: AtomicUsize::new(0),
            wiring,
        }
    }

    pub(crate) fn now_ns(&self) -> u64 {
        self.now_ns.load(Ordering::Acquire)
    }

    /// The monotonic instant of flow time `ns`.
    pub(crate) fn instant_of(&self, ns: u64) -> Instant {
        self.start + Duration::from_nanos(ns.saturating_sub(self.wiring.start_ns))
    }

    /// Moves the clock to `ns` (never back) and wakes every loop, whose timers may now be due.
    pub(crate) fn set(&self, ns: u64) {
        self.now_ns.fetch_max(ns, Ordering::AcqRel);
        for activity in self.loops() {
            activity.wake();
        }
    }

    /// Follows an event loop of this process, for the barrier's answers and for the wake-ups.
    pub(crate) fn register(&self, activity: Weak<dyn LoopActivity>) {
        let mut loops = self.loops.lock().unwrap_or_else(|e| e.into_inner());
        loops.retain(|l| l.strong_count() > 0);
        loops.push(activity);
    }

    /// An event loop of this process found nothing more to do at the time it looked: the master
    /// hears it at once, so that it asks when an answer can be "at rest".
    pub(crate) fn went_idle(&self) {
        if let Some(pusher) = self.pusher.get() {
            pusher.push(self);
        }
    }

    /// An event loop subscribed to input `name`.
    pub(crate) fn subscribed(&self, name: &str) {
        let mut subscribed = self.subscribed.lock().unwrap_or_else(|e| e.into_inner());
        subscribed.insert(name.to_owned());
    }

    /// Of `wired`, the inputs no loop has subscribed to yet.
    pub(crate) fn unsubscribed(&self, wired: &[String]) -> Vec<String> {
        let subscribed = self.subscribed.lock().unwrap_or_else(|e| e.into_inner());
        wired
            .iter()
            .filter(|name| !subscribed.contains(*name))
            .cloned()
            .collect()
    }

    pub(crate) fn loops(&self) -> Vec<Arc<dyn LoopActivity>> {
        let loops = self.loops.lock().unwrap_or_else(|e| e.into_inner());
        loops.iter().filter_map(Weak::upgrade).collect()
    }
}
