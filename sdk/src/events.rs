//! One event loop per operator: inputs, timers, control requests, liveliness changes and the
//! operator's own channels, waited on together (dora's event stream, a ROS 2 wait-set).
//!
//! Zenoh's callbacks put each arrival into a slot and wake the loop; [`Events::next`] returns
//! the first ready source in the order the sources were declared — declare a human input
//! before a camera frame and the human wins when both are ready. There is no polling interval:
//! the loop sleeps on a condition variable until an arrival, the next timer deadline or a
//! shutdown request, which ends the wait at once.
//!
//! ```no_run
//! use std::time::Duration;
//! use hitl_sdk::{In, Node, NodeError};
//! use hitl_schemas::{HumanInput, Image};
//!
//! const HUMAN: In<HumanInput> = In::latest("human");
//! const IMAGE: In<Image> = In::latest("image");
//!
//! enum Ev { Human(HumanInput), Frame(Image), Tick }
//!
//! fn main() -> Result<(), NodeError> {
//!     let node = Node::from_env()?;
//!     let mut events = node.events::<Ev>();
//!     events.on(HUMAN, Ev::Human)?; // declared first: served first
//!     events.on(IMAGE, Ev::Frame)?;
//!     events.timer(Duration::from_millis(20), || Ev::Tick)?;
//!     while let Some(event) = events.next() {
//!         match event.value {
//!             Ev::Human(_) | Ev::Frame(_) | Ev::Tick => {}
//!         }
//!     }
//!     Ok(()) // shutdown was requested
//! }
//! ```

use std::{
    collections::VecDeque,
    sync::{
        atomic::{AtomicBool, Ordering},
        Arc, Condvar, Mutex, MutexGuard,
    },
    time::{Duration, Instant},
};

use hitl_schemas::{DecodeError, Message};
use zenoh::{
    pubsub::Subscriber,
    query::{Query, Queryable},
    sample::{Sample, SampleKind},
    Session, Wait,
};

use crate::{
    flow_time::{Activity, LoopActivity, ReceiveCount},
    keys, now_ns,
    queue::EveryQueue,
    request::Request,
    settle::Settle,
    shutdown::{Shutdown, Wake},
    wiring::{InputMode, Wiring},
    NodeError, Throttle,
};

/// One event: what happened and when the operator's process received it.
#[derive(Debug)]
pub struct Event<E> {
    pub value: E,
    /// Monotonic time of arrival (for ages and deadlines).
    pub received: Instant,
    /// Wall-clock time of arrival, ns since the Unix epoch (comparable with `stamp_ns`).
    pub received_ns: u64,
}

/// An item waiting in a slot, stamped on arrival.
struct Arrival<T> {
    item: T,
    received: Instant,
    received_ns: u64,
}

impl<T> Arrival<T> {
    /// Stamped with flow time (the wall's unless the flow runs on `clock: sim`).
    fn now(item: T) -> Self {
        Arrival {
            item,
            received: crate::now(),
            received_ns: now_ns(),
        }
    }
}

/// Where arrivals wait for the loop. Filled by Zenoh's threads, emptied by [`Events::next`].
enum Slot<E> {
    /// Only the newest message counts (control inputs, images).
    Latest(Option<Arrival<Sample>>),
    /// Every message, oldest first, bounded (see [`EveryQueue`]).
    Every(EveryQueue<Arrival<Sample>>),
    /// Control requests, up to [`CONTROL_QUEUE`]; beyond it a request is not queued (its
    /// asker gets no reply), so a peer flooding requests cannot grow the operator's memory.
    Requests {
        queue: VecDeque<Arrival<Query>>,
        refused: Throttle,
    },
    /// Liveliness changes, up to [`LIVELINESS_QUEUE`], the oldest dropped beyond it.
    Liveliness(VecDeque<Arrival<bool>>),
    /// The operator's own threads' values, up to [`CHANNEL_CAPACITY`]; a sender waits for room.
    Channel(VecDeque<Arrival<E>>),
}

/// Control requests that may wait for the loop; a human or tool sends a few at a time.
pub const CONTROL_QUEUE: usize = 32;
/// Liveliness changes that may wait; only a flapping peer produces more than two.
const LIVELINESS_QUEUE: usize = 64;
/// Values an operator's own threads may queue before [`EventSender::send`] waits for the loop.
pub const CHANNEL_CAPACITY: usize = 1024;

struct Shared<E> {
    slots: Mutex<Vec<Slot<E>>>,
    /// Signalled when a slot fills while the loop waits on it.
    ready: Condvar,
    /// True while the loop waits on `ready`. Written and read only under the lock, so a filler
    /// that finds it false knows the loop looks at the slots before it waits again, and skips
    /// the wake-up: a notify is a futex syscall, per message, on Zenoh's thread.
    loop_waits: AtomicBool,
    /// Signalled when the loop takes from a channel (a full channel's senders wait on it).
    space: Condvar,
    /// Set when the loop is gone: senders stop waiting for room that will never come.
    closed: AtomicBool,
    /// What the flow clock's barrier needs to know of this loop (`clock: sim` only); locked
    /// inside `slots`, so an arrival and its count are one step for a reader.
    activity: Option<Mutex<Activity>>,
}

impl<E> Shared<E> {
    fn lock(&self) -> MutexGuard<'_, Vec<Slot<E>>> {
        self.slots.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Runs `fill` on slot `index` under the lock and wakes the loop.
    fn fill(&self, index: usize, fill: impl FnOnce(&mut Slot<E>)) {
        self.fill_counted(index, None, fill);
    }

    /// [`Self::fill`] for a message on data key `counted`, which the flow clock counts.
    fn fill_counted(&self, index: usize, counted: Option<&str>, fill: impl FnOnce(&mut Slot<E>)) {
        let mut slots = self.lock();
        if let Some(slot) = slots.get_mut(index) {
            fill(slot);
        }
        if let Some(activity) = &self.activity {
            lock(activity).arrived(counted);
        }
        self.wake_loop(slots);
    }

    /// The loop looked at flow time `now_ns` and found nothing to do (called under the lock);
    /// whether it just went idle.
    fn checked(&self, now_ns: u64) -> bool {
        self.activity
            .as_ref()
            .is_some_and(|activity| lock(activity).checked(now_ns))
    }

    /// Releases the lock after a slot filled and wakes the loop if it waits.
    fn wake_loop(&self, slots: MutexGuard<'_, Vec<Slot<E>>>) {
        let waits = self.loop_waits.load(Ordering::Relaxed);
        drop(slots);
        if waits {
            self.ready.notify_one();
        }
    }

    /// The loop's wait on `ready` (for at most `for_at_most`), marked for [`Self::wake_loop`].
    fn wait_ready<'a>(
        &self,
        slots: MutexGuard<'a, Vec<Slot<E>>>,
        for_at_most: Option<Duration>,
    ) -> MutexGuard<'a, Vec<Slot<E>>> {
        self.loop_waits.store(true, Ordering::Relaxed);
        let slots = match for_at_most {
            Some(timeout) => {
                self.ready
                    .wait_timeout(slots, timeout)
                    .unwrap_or_else(|e| e.into_inner())
                    .0
            }
            None => self.ready.wait(slots).unwrap_or_else(|e| e.into_inner()),
        };
        self.loop_waits.store(false, Ordering::Relaxed);
        slots
    }
}

fn lock(activity: &Mutex<Activity>) -> MutexGuard<'_, Activity> {
    activity.lock().unwrap_or_else(|e| e.into_inner())
}

impl<E: Send> LoopActivity for Shared<E> {
    fn report(&self, t_ns: u64) -> (bool, std::collections::BTreeMap<String, u64>) {
        let _slots = self.lock();
        match &self.activity {
            Some(activity) => {
                let activity = lock(activity);
                (activity.idle_at(t_ns), activity.received().clone())
            }
            None => (true, Default::default()),
        }
    }

    fn wake(&self) {
        Wake::wake(self);
    }
}

impl<E: Send> Wake for Shared<E> {
    fn wake(&self) {
        // Taking the lock orders this wake-up after a waiter's last look at the flag.
        drop(self.lock());
        self.ready.notify_all();
        self.space.notify_all();
    }
}

type Decode<E> = Box<dyn FnMut(&Sample) -> Result<E, DecodeError> + Send>;

/// What the loop does with each source, in priority order.
enum Source<E> {
    Input {
        slot: usize,
        name: String,
        decode: Decode<E>,
        errors: Throttle,
        overflow_reported: u64,
    },
    Timer {
        period: Duration,
        next: Instant,
        make: Box<dyn FnMut() -> E + Send>,
    },
    Control {
        slot: usize,
        verb: String,
        key: String,
        make: Box<dyn FnMut(Request) -> E + Send>,
    },
    Liveliness {
        slot: usize,
        make: Box<dyn FnMut(bool) -> E + Send>,
    },
    Channel {
        slot: usize,
    },
}

/// Sends values into an [`Events`] loop from another thread of the operator (a loader, a
/// device reader). Cheap to clone.
pub struct EventSender<E> {
    shared: Arc<Shared<E>>,
    shutdown: Arc<Shutdown>,
    slot: usize,
}

impl<E> Clone for EventSender<E> {
    fn clone(&self) -> Self {
        EventSender {
            shared: Arc::clone(&self.shared),
            shutdown: Arc::clone(&self.shutdown),
            slot: self.slot,
        }
    }
}

impl<E> EventSender<E> {
    /// Queues `value` for the loop. While [`CHANNEL_CAPACITY`] values wait already, it waits
    /// for the loop to take one (backpressure, never unbounded memory); once shutdown was
    /// requested the value is dropped, as the loop will not take it.
    pub fn send(&self, value: E) {
        let mut slots = self.shared.lock();
        loop {
            if self.shutdown.is_requested() || self.shared.closed.load(Ordering::Acquire) {
                return;
            }
            match slots.get_mut(self.slot) {
                Some(Slot::Channel(queue)) if queue.len() < CHANNEL_CAPACITY => {
                    queue.push_back(Arrival::now(value));
                    break;
                }
                Some(Slot::Channel(_)) => {}
                _ => return,
            }
            slots = self
                .shared
                .space
                .wait(slots)
                .unwrap_or_else(|e| e.into_inner());
        }
        self.shared.wake_loop(slots);
    }
}

/// The operator's event loop; see the module documentation. Made by [`crate::Node::events`].
pub struct Events<E> {
    session: Session,
    wiring: Wiring,
    shutdown: Arc<Shutdown>,
    shared: Arc<Shared<E>>,
    sources: Vec<Source<E>>,
    subscribers: Vec<Subscriber<()>>,
    queryables: Vec<Queryable<()>>,
    settle: Arc<Settle>,
}

impl<E: Send + 'static> Events<E> {
    pub(crate) fn new(
        session: Session,
        wiring: Wiring,
        shutdown: Arc<Shutdown>,
        settle: Arc<Settle>,
    ) -> Self {
        let shared = Arc::new(Shared {
            slots: Mutex::new(Vec::new()),
            ready: Condvar::new(),
            loop_waits: AtomicBool::new(false),
            space: Condvar::new(),
            closed: Default::default(),
            activity: crate::flow_time::get().map(|_| Mutex::default()),
        });
        let waker: Arc<dyn Wake> = shared.clone();
        shutdown.register(Arc::downgrade(&waker));
        if let Some(flow) = crate::flow_time::get() {
            let activity: Arc<dyn LoopActivity> = shared.clone();
            flow.register(Arc::downgrade(&activity));
        }
        Events {
            session,
            wiring,
            shutdown,
            shared,
            sources: Vec::new(),
            subscribers: Vec::new(),
            queryables: Vec::new(),
            settle,
        }
    }

    fn add_slot(&self, slot: Slot<E>) -> usize {
        let mut slots = self.shared.lock();
        slots.push(slot);
        slots.len() - 1
    }

    /// Adds the input wired under `name`, typed; `wrap` turns its messages into events. For a
    /// name only known at run time (the recorder's inputs come from the YAML); an operator's own
    /// ports are [`crate::In`] handles, declared with [`Self::on`] and [`Self::on_if_wired`].
    pub fn input<M: Message>(
        &mut self,
        name: &str,
        wrap: impl Fn(M) -> E + Send + 'static,
    ) -> Result<&mut Self, NodeError> {
        self.declare_input(name, wrap, false)
    }

    /// Adds an input that promises every message from the first one it delivers on, for an
    /// operator that accounts for each one (a recorder, a counting sink). An `every` input
    /// holds the first 250 ms of its stream and drops what came before a gap in that time —
    /// samples that took a route that was closing while the peers met (see `probation`) — so
    /// a gap it reports later is a real loss. Control inputs want [`Self::input`]: the hold
    /// delays the stream's start.
    pub fn input_gapless<M: Message>(
        &mut self,
        name: &str,
        wrap: impl Fn(M) -> E + Send + 'static,
    ) -> Result<&mut Self, NodeError> {
        self.declare_input(name, wrap, true)
    }

    /// Whether the dataflow wires an input called `name`.
    pub(crate) fn wires(&self, name: &str) -> bool {
        self.wiring.inputs.contains_key(name)
    }

    pub(crate) fn declare_input<M: Message>(
        &mut self,
        name: &str,
        wrap: impl Fn(M) -> E + Send + 'static,
        gapless: bool,
    ) -> Result<&mut Self, NodeError> {
        let wiring = super::node::wired_input::<M>(&self.wiring, name)?.clone();
        let (slot, holding) = match wiring.mode {
            InputMode::Latest => (Slot::Latest(None), Arc::new(AtomicBool::new(false))),
            InputMode::Every => {
                let queue = EveryQueue::new(wiring.queue, gapless, name);
                let holding = queue.holding();
                (Slot::Every(queue), holding)
            }
        };
        let slot = self.add_slot(slot);
        let shared = Arc::clone(&self.shared);
        let counted = crate::flow_time::get().map(|flow| ReceiveCount::new(&wiring.key, flow));
        // No peer may still be sending blindly when the subscriber appears (see `settle`).
        self.settle.peers(&self.session)?;
        let subscriber = self
            .session
            .declare_subscriber(wiring.key.clone())
            .callback(move |sample| {
                // Decoded outside the lock, and only while the stream's start is held.
                let header = holding.load(Ordering::Acquire).then(|| {
                    super::payload::decode::<M>(sample.payload())
                        .ok()
                        .map(|m| *m.header())
                });
                // Only a flow on the sim's clock counts arrivals: no copy of the key otherwise.
                let key = counted
                    .as_ref()
                    .map(|_| sample.key_expr().as_str().to_owned());
                let counted = counted
                    .as_ref()
                    .zip(key.as_deref())
                    .and_then(|(c, key)| c.key(key));
                let arrival = Arrival::now(sample);
                shared.fill_counted(slot, counted, |s| match s {
                    Slot::Latest(latest) => *latest = Some(arrival),
                    Slot::Every(queue) => {
                        let now = arrival.received;
                        queue.push(arrival, header.flatten(), now);
                    }
                    _ => {}
                })
            })
            .wait()?;
        self.subscribers.push(subscriber);
        if let Some(flow) = crate::flow_time::get() {
            flow.subscribed(name);
        }
        self.sources.push(Source::Input {
            slot,
            name: name.into(),
            decode: Box::new(move |sample| {
                super::payload::decode::<M>(sample.payload()).map(&wrap)
            }),
            errors: Throttle::default(),
            overflow_reported: 0,
        });
        Ok(self)
    }

    /// Adds a periodic timer, first due one period from now. It does not drift (each deadline
    /// follows the previous one) and skips the ticks a late loop missed instead of bursting.
    pub fn timer(
        &mut self,
        period: Duration,
        make: impl FnMut() -> E + Send + 'static,
    ) -> Result<&mut Self, NodeError> {
        if period.is_zero() {
            return Err(NodeError::ZeroPeriod);
        }
        self.sources.push(Source::Timer {
            period,
            next: crate::now() + period,
            make: Box::new(make),
        });
        Ok(self)
    }

    /// Answers the control verb `verb` (`hitl/<flow>/@ctl/<operator>/<verb>`, DESIGN §3): each
    /// request becomes an event the operator replies to.
    pub fn control(
        &mut self,
        verb: &str,
        make: impl FnMut(Request) -> E + Send + 'static,
    ) -> Result<&mut Self, NodeError> {
        let slot = self.add_slot(Slot::Requests {
            queue: VecDeque::new(),
            refused: Throttle::default(),
        });
        let key = keys::control(&self.wiring.flow, &self.wiring.operator, verb);
        let shared = Arc::clone(&self.shared);
        let queryable = self
            .session
            .declare_queryable(key.clone())
            .callback(move |query| {
                shared.fill(slot, |s| {
                    let Slot::Requests { queue, refused } = s else {
                        return;
                    };
                    if queue.len() < CONTROL_QUEUE {
                        queue.push_back(Arrival::now(query));
                    } else if let Some(count) = refused.hit() {
                        tracing::warn!(
                            "control '{}': {CONTROL_QUEUE} requests already wait, dropped one                              unanswered ({count} so far)",
                            query.key_expr()
                        );
                    }
                })
            })
            .wait()?;
        self.queryables.push(queryable);
        self.sources.push(Source::Control {
            slot,
            verb: verb.into(),
            key,
            make: Box::new(make),
        });
        Ok(self)
    }

    /// Follows whether operator `operator` of this flow is alive (its liveliness token): an
    /// event with `true` when it appears (also if it already was), `false` when it goes.
    pub fn liveliness(
        &mut self,
        operator: &str,
        make: impl FnMut(bool) -> E + Send + 'static,
    ) -> Result<&mut Self, NodeError> {
        let slot = self.add_slot(Slot::Liveliness(VecDeque::new()));
        let shared = Arc::clone(&self.shared);
        let subscriber = self
            .session
            .liveliness()
            .declare_subscriber(keys::alive(&self.wiring.flow, operator))
            .history(true)
            .callback(move |sample| {
                let alive = sample.kind() == SampleKind::Put;
                shared.fill(slot, |s| {
                    if let Slot::Liveliness(queue) = s {
                        if queue.len() >= LIVELINESS_QUEUE {
                            queue.pop_front();
                        }
                        queue.push_back(Arrival::now(alive));
                    }
                })
            })
            .wait()?;
        self.subscribers.push(subscriber);
        self.sources.push(Source::Liveliness {
            slot,
            make: Box::new(make),
        });
        Ok(self)
    }

    /// A channel into the loop for the operator's own threads, at this point of the priority
    /// order.
    pub fn channel(&mut self) -> EventSender<E> {
        let slot = self.add_slot(Slot::Channel(VecDeque::new()));
        self.sources.push(Source::Channel { slot });
        EventSender {
            shared: Arc::clone(&self.shared),
            shutdown: Arc::clone(&self.shutdown),
            slot,
        }
    }

    /// Waits for the next event; `None` once shutdown was requested.
    #[allow(clippy::should_implement_trait)] // not an Iterator: borrows the sources mutably
    pub fn next(&mut self) -> Option<Event<E>> {
        match self.wait(None) {
            Waited::Event(event) => Some(event),
            Waited::Timeout | Waited::Shutdown => None,
        }
    }

    /// Waits at most `timeout`; `None` on timeout or shutdown (see [`Self::is_running`]).
    pub fn next_timeout(&mut self, timeout: Duration) -> Option<Event<E>> {
        match self.wait(Some(Instant::now() + timeout)) {
            Waited::Event(event) => Some(event),
            Waited::Timeout | Waited::Shutdown => None,
        }
    }

    /// The next event if one is ready now.
    pub fn try_next(&mut self) -> Option<Event<E>> {
        self.next_timeout(Duration::ZERO)
    }

    /// The next of this loop's own timers that is due now, leaving every arrival for a later
    /// call: what a flow-time master takes between the substeps of one step, so that the other
    /// operators' messages are all handled at the step's boundary, however fast they came.
    pub fn try_next_timer(&mut self) -> Option<Event<E>> {
        let now = crate::now();
        let index = self.sources.iter_mut().position(|source| match source {
            Source::Timer { period, next, .. } => fire(period, next, now),
            _ => false,
        })?;
        self.make_event(index, Taken::Timer)
    }

    /// Messages of every input that arrived but could not be decoded.
    pub fn decode_errors(&self) -> u64 {
        self.sources
            .iter()
            .map(|s| match s {
                Source::Input { errors, .. } => errors.count(),
                _ => 0,
            })
            .sum()
    }

    /// The next event already waiting, without waiting and even after shutdown was requested:
    /// what a recorder calls once [`Self::next`] returned `None`, to write what it was given
    /// before it stops. `None` once nothing is ready. Messages keep arriving until the node is
    /// dropped, so drain a bounded number.
    pub fn pending(&mut self) -> Option<Event<E>> {
        loop {
            let (index, arrival) = {
                let mut slots = self.shared.lock();
                first_ready(&mut self.sources, &mut slots, crate::now(), true)?
            };
            if matches!(arrival, Taken::Value(_)) {
                self.shared.space.notify_all();
            }
            if let Some(event) = self.make_event(index, arrival) {
                return Some(event);
            }
        }
    }

    /// False once shutdown was requested.
    pub fn is_running(&self) -> bool {
        !self.shutdown.is_requested()
    }

    /// Waits for the first ready source until `deadline` (wall time). Timers and input holds
    /// are due in flow time: in wall time the loop sleeps until the earliest; in a `clock: sim`
    /// flow the clock's every move wakes it instead.
    fn wait(&mut self, deadline: Option<Instant>) -> Waited<E> {
        let flow = crate::flow_time::get();
        loop {
            let (index, arrival) = {
                let mut slots = self.shared.lock();
                loop {
                    if self.shutdown.is_requested() {
                        return Waited::Shutdown;
                    }
                    let flow_ns = flow.map(|f| f.now_ns());
                    let now = match (flow, flow_ns) {
                        (Some(f), Some(ns)) => f.instant_of(ns),
                        _ => Instant::now(),
                    };
                    if let Some(found) = first_ready(&mut self.sources, &mut slots, now, false) {
                        break found;
                    }
                    // In wall time the instant the sources were looked at: a timer that came
                    // due since is served by the next look, never taken for the caller's timeout.
                    let wall = if flow_ns.is_some() {
                        Instant::now()
                    } else {
                        now
                    };
                    let wake_at = match (flow, flow_ns) {
                        (Some(flow), Some(ns)) => {
                            if self.shared.checked(ns) {
                                // Told outside the lock (the answer reads every loop's), then
                                // a fresh look: something may have come meanwhile.
                                drop(slots);
                                flow.went_idle();
                                slots = self.shared.lock();
                                continue;
                            }
                            deadline
                        }
                        _ => next_deadline(&self.sources, &slots, deadline),
                    };
                    match wake_at {
                        Some(at) if at <= wall => return Waited::Timeout,
                        Some(at) => slots = self.shared.wait_ready(slots, Some(at - wall)),
                        None => slots = self.shared.wait_ready(slots, None),
                    }
                }
            };
            if matches!(arrival, Taken::Value(_)) {
                self.shared.space.notify_all();
            }
            // Decoding and the operator's wrapping run outside the lock.
            if let Some(event) = self.make_event(index, arrival) {
                return Waited::Event(event);
            }
        }
    }

    fn make_event(&mut self, index: usize, arrival: Taken<E>) -> Option<Event<E>> {
        let source = self.sources.get_mut(index)?;
        let (value, received, received_ns) = match (source, arrival) {
            (
                Source::Input {
                    name,
                    decode,
                    errors,
                    overflow_reported,
                    ..
                },
                Taken::Sample(a, overflowed),
            ) => {
                if overflowed > *overflow_reported {
                    tracing::warn!(
                        "input '{name}': queue full, dropped {} oldest message(s) so far; the \
                         operator is slower than the input",
                        overflowed
                    );
                    *overflow_reported = overflowed;
                }
                match decode(&a.item) {
                    Ok(value) => (value, a.received, a.received_ns),
                    Err(error) => {
                        if let Some(count) = errors.hit() {
                            tracing::warn!(
                                "input '{name}' from {}: dropped undecodable message ({count} so \
                                 far): {error}",
                                a.item.key_expr(),
                            );
                        }
                        return None;
                    }
                }
            }
            (Source::Timer { make, .. }, Taken::Timer) => (make(), crate::now(), now_ns()),
            (
                Source::Control {
                    verb, key, make, ..
                },
                Taken::Query(a),
            ) => (
                make(Request::new(a.item, verb.clone(), key.clone())),
                a.received,
                a.received_ns,
            ),
            (Source::Liveliness { make, .. }, Taken::Alive(a)) => {
                (make(a.item), a.received, a.received_ns)
            }
            (Source::Channel { .. }, Taken::Value(a)) => (a.item, a.received, a.received_ns),
            _ => return None,
        };
        Some(Event {
            value,
            received,
            received_ns,
        })
    }
}

enum Waited<E> {
    Event(Event<E>),
    Timeout,
    Shutdown,
}

/// What [`first_ready`] took out of a slot, still undecoded.
enum Taken<E> {
    Sample(Arrival<Sample>, u64),
    Timer,
    Query(Arrival<Query>),
    Alive(Arrival<bool>),
    Value(Arrival<E>),
}

/// Takes the first ready source in priority order, rescheduling a due timer.
fn first_ready<E>(
    sources: &mut [Source<E>],
    slots: &mut [Slot<E>],
    now: Instant,
    drain: bool,
) -> Option<(usize, Taken<E>)> {
    for (index, source) in sources.iter_mut().enumerate() {
        let taken = match source {
            Source::Timer { period, next, .. } => fire(period, next, now).then_some(Taken::Timer),
            Source::Input { slot, .. }
            | Source::Control { slot, .. }
            | Source::Liveliness { slot, .. }
            | Source::Channel { slot } => match slots.get_mut(*slot) {
                Some(Slot::Latest(latest)) => latest.take().map(|a| Taken::Sample(a, 0)),
                Some(Slot::Every(queue)) => queue
                    .pop((!drain).then_some(now))
                    .map(|(a, overflowed)| Taken::Sample(a, overflowed)),
                Some(Slot::Requests { queue, .. }) => queue.pop_front().map(Taken::Query),
                Some(Slot::Liveliness(queue)) => queue.pop_front().map(Taken::Alive),
                Some(Slot::Channel(queue)) => queue.pop_front().map(Taken::Value),
                None => None,
            },
        };
        if let Some(taken) = taken {
            return Some((index, taken));
        }
    }
    None
}

/// Whether a timer of `period` due at `next` fires at `now`; if so, its next deadline.
fn fire(period: &Duration, next: &mut Instant, now: Instant) -> bool {
    if *next > now {
        return false;
    }
    *next += *period;
    if *next <= now {
        *next = now + *period; // skip what a late loop missed
    }
    true
}

/// The earliest of the timers' deadlines, the ends of inputs' holds and the caller's.
fn next_deadline<E>(
    sources: &[Source<E>],
    slots: &[Slot<E>],
    deadline: Option<Instant>,
) -> Option<Instant> {
    let holds = slots.iter().filter_map(|slot| match slot {
        Slot::Every(queue) => queue.deadline(),
        _ => None,
    });
    sources
        .iter()
        .filter_map(|s| match s {
            Source::Timer { next, .. } => Some(*next),
            _ => None,
        })
        .chain(holds)
        .chain(deadline)
        .min()
}

impl<E> Drop for Events<E> {
    fn drop(&mut self) {
        // Under the lock, so a sender cannot miss it between its look and its wait.
        let slots = self.shared.lock();
        self.shared.closed.store(true, Ordering::Release);
        drop(slots);
        self.shared.space.notify_all();
        // Undeclare explicitly so peers see the subscriptions go before the session closes.
        for subscriber in self.subscribers.drain(..) {
            let _ = subscriber.undeclare().wait();
        }
        for queryable in self.queryables.drain(..) {
            let _ = queryable.undeclare().wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ready_slots_are_served_in_priority_order() {
        let mut sources: Vec<Source<u8>> =
            vec![Source::Channel { slot: 0 }, Source::Channel { slot: 1 }];
        let mut slots: Vec<Slot<u8>> = vec![
            Slot::Channel(VecDeque::new()),
            Slot::Channel(VecDeque::from([Arrival::now(2)])),
        ];
        if let Some(Slot::Channel(q)) = slots.get_mut(0) {
            q.push_back(Arrival::now(1));
        }
        let order: Vec<u8> = std::iter::from_fn(|| {
            match first_ready(&mut sources, &mut slots, Instant::now(), false)? {
                (_, Taken::Value(a)) => Some(a.item),
                _ => None,
            }
        })
        .collect();
        assert_eq!(order, vec![1, 2]);
    }

    #[test]
    fn a_late_timer_skips_missed_ticks() {
        let start = Instant::now();
        let period = Duration::from_millis(10);
        let mut sources: Vec<Source<u8>> = vec![Source::Timer {
            period,
            next: start,
            make: Box::new(|| 0),
        }];
        let mut slots: Vec<Slot<u8>> = Vec::new();
        let late = start + Duration::from_millis(55);
        assert!(first_ready(&mut sources, &mut slots, late, false).is_some());
        assert!(first_ready(&mut sources, &mut slots, late, false).is_none());
        assert_eq!(next_deadline(&sources, &[], None), Some(late + period));
    }
}
