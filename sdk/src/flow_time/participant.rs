//! Every operator's side of the barrier: it follows the flow's time and answers the master's
//! waves from its loops and counts, on Zenoh's thread (a busy loop answers "busy", not late).

use std::sync::Arc;

use zenoh::{
    pubsub::{Publisher, Subscriber},
    qos::{CongestionControl, Priority},
    query::Queryable,
    Session, Wait,
};

use super::{FlowTime, StepReport};
use crate::{keys, NodeError};

/// Held by the node for as long as it runs.
pub(crate) struct Participant {
    _time: Subscriber<()>,
    _step: Queryable<()>,
}

impl Participant {
    pub(crate) fn join(
        session: &Session,
        flow_name: &str,
        operator: &str,
        wired: Vec<String>,
        flow: &Arc<FlowTime>,
    ) -> Result<Participant, NodeError> {
        let clock = Arc::clone(flow);
        let time = session
            .declare_subscriber(keys::flow_time(flow_name))
            .callback(move |sample| {
                let bytes = sample.payload().to_bytes();
                if let Ok(ns) = <[u8; 8]>::try_from(bytes.as_ref()) {
                    clock.set(u64::from_le_bytes(ns));
                }
            })
            .wait()?;
        let key = keys::step(flow_name, operator);
        let publisher = session
            .declare_publisher(key.clone())
            .priority(Priority::InteractiveHigh)
            .express(true)
            .congestion_control(CongestionControl::Block)
            .wait()?;
        let answering = Arc::clone(flow);
        let me = operator.to_owned();
        let also = wired.clone();
        let step = session
            .declare_queryable(key)
            .callback(move |query| {
                let body = answer(&answering, &me, &also);
                let _ = query.reply(query.key_expr().clone(), body).wait();
            })
            .wait()?;
        // The master answers for itself; a second node in one process (tests) keeps the
        // first one's.
        if flow.wiring.master != operator {
            let _ = flow.pusher.set(Pusher {
                publisher,
                operator: operator.to_owned(),
                wired,
            });
        }
        Ok(Participant {
            _time: time,
            _step: step,
        })
    }
}

/// Puts this process's report when one of its loops went idle (see [`FlowTime::went_idle`]).
pub(crate) struct Pusher {
    publisher: Publisher<'static>,
    operator: String,
    wired: Vec<String>,
}

impl Pusher {
    pub(crate) fn push(&self, flow: &FlowTime) {
        let body = answer(flow, &self.operator, &self.wired);
        if let Err(error) = self.publisher.put(body).wait() {
            tracing::debug!("flow time: could not tell the master this operator is idle: {error}");
        }
    }
}

/// The report as JSON, pushed or asked for. Until the first step an operator is still starting:
/// ready once it listens on every input it is wired to.
fn answer(flow: &FlowTime, operator: &str, wired: &[String]) -> Vec<u8> {
    let mut report = report(flow, operator, false);
    if report.t_ns == flow.wiring.start_ns {
        report.unsubscribed = flow.unsubscribed(wired);
        report.idle &= report.unsubscribed.is_empty();
    }
    serde_json::to_vec(&report).unwrap_or_default()
}

/// This process's answer: its sends (read first: a send after it only makes the sums differ),
/// then every loop's state. The master's own loop is busy with the barrier itself, so it
/// answers for itself with `count_loops_idle`.
pub(crate) fn report(flow: &FlowTime, operator: &str, count_loops_idle: bool) -> StepReport {
    let t_ns = flow.now_ns();
    let sent = flow.sent.snapshot();
    // Work on the operator's own threads counts as not idle (see `busy`).
    let mut idle = !flow.is_busy();
    let mut received = std::collections::BTreeMap::new();
    for activity in flow.loops() {
        let (loop_idle, counts) = activity.report(t_ns);
        idle &= loop_idle || count_loops_idle;
        for (key, n) in counts {
            *received.entry(key).or_insert(0) += n;
        }
    }
    StepReport {
        operator: operator.to_owned(),
        t_ns,
        idle,
        sent,
        received,
        unsubscribed: Vec::new(),
    }
}
