//! The operator that advances the flow's time (the vehicle simulator): it steps the clock,
//! publishes each step's time, and holds the next step until a wave of reports shows the flow
//! at rest (see [`super::barrier`]).

use std::{
    collections::{BTreeMap, BTreeSet},
    sync::{Arc, Condvar, Mutex},
    time::{Duration, Instant},
};

use zenoh::{
    pubsub::{Publisher, Subscriber},
    qos::{CongestionControl, Priority},
    query::{ConsolidationMode, QueryTarget},
    sample::SampleKind,
    Session, Wait,
};

use super::{participant, FlowTime, StepReport, Verdict, Waves};
use crate::{keys, shutdown::Shutdown, Node, NodeError};

/// How long one wave waits for its answers: an operator stopped by a debugger or a SIGSTOP
/// answers none, and the wave asks again.
const WAVE_TIMEOUT: Duration = Duration::from_secs(1);
/// Sums that stay unequal while every operator is idle for this long (wall time) mean deliveries
/// that were lost, not late: written off with a warning, so a flow never freezes on them.
const LOST_AFTER: Duration = Duration::from_millis(500);
/// How long the master waits for the operators to say they went idle before it asks anyway
/// (a report pushed on a congested link may be lost).
const PUSH_WAIT: Duration = Duration::from_millis(50);
/// A step held this long (wall time) is reported, then every [`HELD_REPORT_EVERY`].
const HELD_REPORT_AFTER: Duration = Duration::from_secs(2);
const HELD_REPORT_EVERY: Duration = Duration::from_secs(5);

/// See [`Master::pace`].
#[derive(Debug, Clone, Copy)]
pub struct Pace {
    pub flow: Duration,
    pub wall: Duration,
    pub steps: u64,
    /// Rounds of reports the steps took (at least two each).
    pub waves: u64,
}

impl std::fmt::Display for Pace {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let wall = self.wall.as_secs_f64();
        write!(
            f,
            "{:.1} s of flow time in {wall:.1} s ({:.1}× real time, {} steps",
            self.flow.as_secs_f64(),
            self.flow.as_secs_f64() / wall.max(1e-9),
            self.steps
        )?;
        if self.steps > 0 {
            write!(
                f,
                ", {:.2} ms and {:.1} waves each",
                wall * 1e3 / self.steps as f64,
                self.waves as f64 / self.steps as f64
            )?;
        }
        write!(f, ")")
    }
}

/// The flow's clock, held by the operator the dataflow names its master.
pub struct Master {
    session: Session,
    flow: Arc<FlowTime>,
    flow_name: String,
    me: String,
    publisher: Publisher<'static>,
    /// Operators of the flow that are alive now (their liveliness tokens).
    alive: Arc<Mutex<BTreeSet<String>>>,
    _alive: Subscriber<()>,
    waves: Waves,
    /// The latest report each operator pushed when it went idle.
    pushed: Arc<(Mutex<BTreeMap<String, StepReport>>, Condvar)>,
    _pushed: Subscriber<()>,
    /// Every participant has answered once: from then on one that is gone is not waited for.
    joined: bool,
    shutdown: Arc<Shutdown>,
    /// Wall time of the first sync and the steps since, for [`Self::pace`].
    began: Option<Instant>,
    steps: u64,
    waves_asked: u64,
    /// The time last announced, and what this operator had sent when the flow last rested.
    announced_ns: Option<u64>,
    sent_at_rest: Option<BTreeMap<String, u64>>,
}

impl Master {
    /// The clock master if `node` is the one a `clock: sim` flow names; `None` in wall time or
    /// for any other operator.
    pub fn of(node: &Node) -> Result<Option<Master>, NodeError> {
        let Some(flow) = super::get() else {
            return Ok(None);
        };
        if flow.wiring.master != node.name() {
            return Ok(None);
        }
        let session = node.session().clone();
        let publisher = session
            .declare_publisher(keys::flow_time(node.flow()))
            .priority(Priority::InteractiveHigh)
            .express(true)
            .congestion_control(CongestionControl::Block)
            .wait()?;
        let alive = Arc::new(Mutex::new(BTreeSet::new()));
        let following = Arc::clone(&alive);
        let alive_subscriber = session
            .liveliness()
            .declare_subscriber(keys::all_alive(node.flow()))
            .history(true)
            .callback(move |sample| {
                let Some(op) = sample.key_expr().as_str().rsplit('/').next() else {
                    return;
                };
                let mut alive = following.lock().unwrap_or_else(|e| e.into_inner());
                if sample.kind() == SampleKind::Put {
                    alive.insert(op.to_owned());
                } else {
                    alive.remove(op);
                }
            })
            .wait()?;
        let pushed: Arc<(Mutex<BTreeMap<String, StepReport>>, Condvar)> = Arc::default();
        let filling = Arc::clone(&pushed);
        let pushed_subscriber = session
            .declare_subscriber(keys::step(node.flow(), "*"))
            .callback(move |sample| {
                let Ok(report) = serde_json::from_slice::<StepReport>(&sample.payload().to_bytes())
                else {
                    return;
                };
                let (reports, changed) = &*filling;
                let mut reports = reports.lock().unwrap_or_else(|e| e.into_inner());
                reports.insert(report.operator.clone(), report);
                changed.notify_all();
            })
            .wait()?;
        Ok(Some(Master {
            pushed,
            _pushed: pushed_subscriber,
            session,
            flow: Arc::clone(flow),
            flow_name: node.flow().to_owned(),
            me: node.name().to_owned(),
            publisher,
            alive,
            _alive: alive_subscriber,
            waves: Waves::default(),
            joined: false,
            shutdown: node.shutdown_flag(),
            began: None,
            steps: 0,
            waves_asked: 0,
            announced_ns: None,
            sent_at_rest: None,
        }))
    }

    /// Flow time now, ns since the Unix epoch.
    pub fn now_ns(&self) -> u64 {
        self.flow.now_ns()
    }

    /// The monotonic instant of flow time now.
    pub fn now(&self) -> Instant {
        self.flow.instant_of(self.flow.now_ns())
    }

    /// Moves this process's clock on by `step` (the others see it at the next [`Self::sync`]);
    /// its own timers due by then fire at its loop's next look.
    pub fn advance(&self, step: Duration) {
        let step_ns = u64::try_from(step.as_nanos()).unwrap_or(u64::MAX);
        self.flow.set(self.flow.now_ns().saturating_add(step_ns));
    }

    /// Publishes the time without waiting for anyone: while the flow stops, so that what is
    /// still sent is not stamped ahead of its receivers' clocks.
    pub fn announce(&self) -> Result<(), NodeError> {
        self.publisher
            .put(self.flow.now_ns().to_le_bytes().to_vec())
            .wait()?;
        Ok(())
    }

    /// How fast the flow ran since its start: flow time and wall time elapsed, and the steps
    /// (barriers) between them.
    pub fn pace(&self) -> Pace {
        Pace {
            flow: Duration::from_nanos(
                self.flow.now_ns().saturating_sub(self.flow.wiring.start_ns),
            ),
            wall: self.began.map_or(Duration::ZERO, |b| b.elapsed()),
            steps: self.steps,
            waves: self.waves_asked,
        }
    }

    /// Publishes the time and waits until every operator has handled everything up to it and
    /// nothing is on the way. `false` once shutdown was requested meanwhile.
    ///
    /// In two phases. What this operator sent since the last rest (its substeps' outputs) first
    /// settles at the time last announced: every receiver handles it, and whatever that makes
    /// them send arrives, before any clock moves. Only then is the new time announced and its
    /// timers settle. Otherwise a receiver handled a substep's output at its old time or, when
    /// the announcement overtook it (it travels at a higher priority), at the new one, and two
    /// runs of the same flow parted by a step.
    pub fn sync(&mut self) -> Result<bool, NodeError> {
        self.began.get_or_insert_with(Instant::now);
        self.steps += 1;
        let sent = self.flow.sent.snapshot();
        if let Some(announced) = self.announced_ns {
            if self.sent_at_rest.as_ref() != Some(&sent) && !self.settle(announced)? {
                return Ok(false);
            }
        }
        let t_ns = self.flow.now_ns();
        self.announce()?;
        self.announced_ns = Some(t_ns);
        let rested = self.settle(t_ns)?;
        self.sent_at_rest = Some(self.flow.sent.snapshot());
        Ok(rested)
    }

    /// Waits until every operator is idle at `t_ns` and nothing is on the way.
    fn settle(&mut self, t_ns: u64) -> Result<bool, NodeError> {
        self.waves.begin();
        let started = Instant::now();
        let mut next_report = started + HELD_REPORT_AFTER;
        let mut unbalanced_since: Option<Instant> = None;
        let mut used_pushed: Option<Vec<StepReport>> = None;
        loop {
            if self.shutdown.is_requested() {
                return Ok(false);
            }
            let expected = self.expected();
            // What the operators said when they went idle counts as the first of two waves:
            // each said it before this question, so the four-counter rule holds.
            // Used once: pushes that did not confirm are not used again, so that waves asked
            // one after the other are compared with each other (one operator whose threads send
            // without a push would hold the step forever otherwise).
            match self.wait_pushed(t_ns, &expected) {
                Some(pushed) if used_pushed.as_ref() != Some(&pushed) => {
                    used_pushed = Some(pushed.clone());
                    self.waves.begin();
                    self.waves.observe(t_ns, &expected, pushed);
                }
                _ => {}
            }
            let wave = self.wave()?;
            self.waves_asked += 1;
            let verdict = self.waves.observe(t_ns, &expected, wave);
            match &verdict {
                Verdict::Rest => {
                    self.joined = true;
                    return Ok(true);
                }
                Verdict::Unbalanced(imbalance) => {
                    let outside = imbalance.values().all(|n| *n > 0);
                    let since = *unbalanced_since.get_or_insert_with(Instant::now);
                    if !self.joined || outside || since.elapsed() >= LOST_AFTER {
                        self.write_off(imbalance, outside);
                        self.joined = true;
                        return Ok(true);
                    }
                    // Idle and unchanged: a message on the way. Give it the time to land.
                    std::thread::yield_now();
                }
                Verdict::Missing(_) if !self.joined => {
                    // Operators still starting: what is waited for is another process.
                    std::thread::sleep(Duration::from_millis(5));
                }
                Verdict::Missing(_) | Verdict::Busy(_) | Verdict::Changing => {}
            }
            if Instant::now() >= next_report {
                next_report += HELD_REPORT_EVERY;
                self.report_held(started, &verdict);
            }
        }
    }

    /// Waits (at most [`PUSH_WAIT`]) until every expected operator has pushed a report idle at
    /// `t_ns` and the sums agree; those reports, this one's own among them.
    fn wait_pushed(&self, t_ns: u64, expected: &BTreeSet<String>) -> Option<Vec<StepReport>> {
        let deadline = Instant::now() + PUSH_WAIT;
        let (reports, changed) = &*self.pushed;
        let mut reports = reports.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            let mut wave = vec![participant::report(&self.flow, &self.me, true)];
            wave.extend(
                expected
                    .iter()
                    .filter(|op| **op != self.me)
                    .filter_map(|op| reports.get(op))
                    .filter(|r| r.idle && r.t_ns >= t_ns)
                    .cloned(),
            );
            if wave.len() == expected.len() && self.waves.balanced(&wave) {
                return Some(wave);
            }
            let now = Instant::now();
            if now >= deadline || self.shutdown.is_requested() {
                return None;
            }
            reports = changed
                .wait_timeout(reports, deadline - now)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    /// Who must answer: every participant until all have once, then those alive.
    fn expected(&self) -> BTreeSet<String> {
        let alive = self.alive.lock().unwrap_or_else(|e| e.into_inner());
        self.flow
            .wiring
            .participants
            .iter()
            .filter(|op| !self.joined || alive.contains(*op) || **op == self.me)
            .cloned()
            .collect()
    }

    /// One wave: every operator's answer, and this one's own.
    fn wave(&self) -> Result<Vec<StepReport>, NodeError> {
        let replies = self
            .session
            .get(keys::step(&self.flow_name, "*"))
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(WAVE_TIMEOUT)
            .wait()?;
        let mut wave = vec![participant::report(&self.flow, &self.me, true)];
        while let Ok(reply) = replies.recv() {
            let Ok(sample) = reply.result() else {
                continue;
            };
            match serde_json::from_slice::<StepReport>(&sample.payload().to_bytes()) {
                Ok(report) if report.operator != self.me => wave.push(report),
                Ok(_) => {}
                Err(error) => tracing::warn!(
                    "flow time: an unreadable step report on {}: {error}",
                    sample.key_expr()
                ),
            }
        }
        Ok(wave)
    }

    fn write_off(&mut self, imbalance: &std::collections::BTreeMap<String, i64>, outside: bool) {
        let keys: Vec<String> = imbalance
            .iter()
            .map(|(key, n)| format!("{key} ({n:+})"))
            .collect();
        if !self.joined {
            // Sent before every subscriber was there: lost in wall time too.
            tracing::debug!("flow time: at the start, deliveries never made: {keys:?}");
        } else if outside {
            tracing::warn!(
                "flow time: messages from outside the flow on {} (a `topic pub`?); they do not \
                 hold the clock",
                keys.join(", ")
            );
        } else {
            tracing::warn!(
                "flow time: deliveries lost on {} (an operator restarted or dropped them); the \
                 flow goes on without them",
                keys.join(", ")
            );
        }
        self.waves.absorb(imbalance);
    }

    fn report_held(&self, started: Instant, verdict: &Verdict) {
        let why = match verdict {
            Verdict::Missing(ops) => format!("no answer from {}", ops.join(", ")),
            Verdict::Busy(ops) => format!("{} still busy", ops.join(", ")),
            Verdict::Changing => "messages still moving".to_owned(),
            Verdict::Unbalanced(keys) => format!("messages on the way on {keys:?}"),
            Verdict::Rest => return,
        };
        tracing::warn!(
            "flow time held for {:.1} s at this step: {why}",
            started.elapsed().as_secs_f64()
        );
    }
}
