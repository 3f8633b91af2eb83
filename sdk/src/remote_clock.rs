//! Another operator's clock, as seen from this one: how far its `now_ns` is from ours.
//!
//! Every node answers `hitl/<flow>/@clock/<operator>` with its `now_ns` from Zenoh's thread
//! ([`answer`]). A receiver that judges the age of what an operator sends (the vehicle, of its
//! commands) follows that operator's clock ([`RemoteClock::follow`]): a thread asks it, as NTP
//! does, and keeps the estimate of the exchange with the shortest round trip of the last few,
//! which bounds its error by half that round trip. A stamp of the sender is then a time of ours
//! by subtracting the offset. Until the first answer the offset is unknown, and so is the age
//! of anything the sender stamped.

use std::{
    collections::VecDeque,
    sync::{Arc, Mutex, Weak},
    time::Duration,
};

use zenoh::{query::Query, Session, Wait};

use crate::{keys, now_ns, shutdown::Shutdown};

/// How long one question waits for its answer.
const ASK_TIMEOUT: Duration = Duration::from_secs(1);
/// Between questions until the first answer, and after it.
const ASK_UNTIL_KNOWN: Duration = Duration::from_millis(100);
const ASK_WHEN_KNOWN: Duration = Duration::from_secs(2);
/// The exchanges the estimate is chosen from (the shortest round trip wins): clocks drift
/// slowly, and an exchange delayed by a busy link says least.
const KEPT: usize = 8;
/// A change of the estimate worth a log line.
const LOG_CHANGE_NS: i64 = 1_000_000;

/// The sender's clock minus ours, within `error_ns` either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ClockOffset {
    pub offset_ns: i64,
    pub error_ns: u64,
}

impl ClockOffset {
    /// One exchange: asked at `asked_ns`, the answer `remote_ns`, back at `answered_ns`.
    pub fn from_exchange(asked_ns: u64, remote_ns: u64, answered_ns: u64) -> Option<Self> {
        let round_trip = answered_ns.checked_sub(asked_ns)?;
        let midpoint = i128::from(asked_ns) + i128::from(round_trip / 2);
        let offset = i64::try_from(i128::from(remote_ns) - midpoint).ok()?;
        Some(ClockOffset {
            offset_ns: offset,
            error_ns: round_trip.div_ceil(2),
        })
    }

    /// Nanoseconds between a sender's `stamp_ns` and our `received_ns`, in our clock: positive
    /// when the stamp is in the past.
    pub fn age_ns(&self, stamp_ns: u64, received_ns: u64) -> i128 {
        i128::from(received_ns) - (i128::from(stamp_ns) - i128::from(self.offset_ns))
    }
}

/// Answers questions on this node's clock key (declared once per node).
pub(crate) fn answer(query: &Query) {
    let _ = query
        .reply(query.key_expr().clone(), now_ns().to_le_bytes().to_vec())
        .wait();
}

/// The followed clock's estimate, updated by a thread of its own.
#[derive(Debug, Clone)]
pub struct RemoteClock {
    operator: String,
    estimate: Arc<Mutex<Option<ClockOffset>>>,
}

impl RemoteClock {
    /// Starts following `operator`'s clock in `flow`. The thread stops when every handle is
    /// dropped or shutdown is requested.
    pub(crate) fn follow(
        session: &Session,
        flow: &str,
        operator: &str,
        shutdown: &Arc<Shutdown>,
    ) -> std::io::Result<RemoteClock> {
        let clock = RemoteClock {
            operator: operator.to_owned(),
            estimate: Arc::default(),
        };
        let asker = Asker {
            session: session.clone(),
            key: keys::clock(flow, operator),
            operator: operator.to_owned(),
            estimate: Arc::downgrade(&clock.estimate),
            shutdown: Arc::clone(shutdown),
            exchanges: VecDeque::new(),
        };
        std::thread::Builder::new()
            .name(format!("clock-{operator}"))
            .spawn(move || asker.run())?;
        Ok(clock)
    }

    /// The operator whose clock this is.
    pub fn operator(&self) -> &str {
        &self.operator
    }

    /// The offset now, if an answer came.
    pub fn offset(&self) -> Option<ClockOffset> {
        *self.estimate.lock().unwrap_or_else(|e| e.into_inner())
    }
}

struct Asker {
    session: Session,
    key: String,
    operator: String,
    estimate: Weak<Mutex<Option<ClockOffset>>>,
    shutdown: Arc<Shutdown>,
    exchanges: VecDeque<ClockOffset>,
}

impl Asker {
    fn run(mut self) {
        let mut logged: Option<ClockOffset> = None;
        loop {
            let Some(estimate) = self.estimate.upgrade() else {
                return;
            };
            if self.shutdown.is_requested() {
                return;
            }
            if let Some(exchange) = self.ask() {
                self.exchanges.push_back(exchange);
                if self.exchanges.len() > KEPT {
                    self.exchanges.pop_front();
                }
            }
            let best = self.exchanges.iter().min_by_key(|e| e.error_ns).copied();
            *estimate.lock().unwrap_or_else(|e| e.into_inner()) = best;
            drop(estimate);
            if let Some(best) = best {
                let changed =
                    logged.is_none_or(|l| (l.offset_ns - best.offset_ns).abs() >= LOG_CHANGE_NS);
                if changed {
                    tracing::info!(
                        "clock of '{}': {:+.3} ms from ours (±{:.3} ms)",
                        self.operator,
                        best.offset_ns as f64 / 1e6,
                        best.error_ns as f64 / 1e6
                    );
                    logged = Some(best);
                }
            }
            let pause = if best.is_some() {
                ASK_WHEN_KNOWN
            } else {
                ASK_UNTIL_KNOWN
            };
            // A detached thread: at shutdown it ends within a pause, and holds nothing up.
            std::thread::sleep(pause);
        }
    }

    /// One exchange; the first well-formed answer counts.
    fn ask(&self) -> Option<ClockOffset> {
        let asked_ns = now_ns();
        let replies = self
            .session
            .get(&self.key)
            .timeout(ASK_TIMEOUT)
            .wait()
            .ok()?;
        while let Ok(reply) = replies.recv() {
            let answered_ns = now_ns();
            let Ok(sample) = reply.result() else {
                continue;
            };
            let bytes = sample.payload().to_bytes();
            let Ok(remote) = <[u8; 8]>::try_from(&bytes[..]) else {
                continue;
            };
            return ClockOffset::from_exchange(asked_ns, u64::from_le_bytes(remote), answered_ns);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_exchange_puts_the_remote_time_at_the_round_trips_middle() {
        // Asked at 1000, answered 1100 by a clock 5000 ahead (it read 6050 at our 1050).
        let offset = ClockOffset::from_exchange(1_000, 6_050, 1_100).unwrap();
        assert_eq!(
            offset,
            ClockOffset {
                offset_ns: 5_000,
                error_ns: 50
            }
        );
        // Its stamp 6050 is our 1050: received at 1100, 50 ns old.
        assert_eq!(offset.age_ns(6_050, 1_100), 50);
    }

    #[test]
    fn an_answer_before_its_question_is_no_exchange() {
        assert_eq!(ClockOffset::from_exchange(1_000, 5, 999), None);
    }
}
