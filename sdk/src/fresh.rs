//! Acting on each command once, and only while it is fresh: the rule a receiver applies to
//! messages that move something (the vehicle's commands, the human's input at the arbiter).
//!
//! A message is named by its stream (`header.stream`, one output of one run of its sender) and
//! its seq. The receiver follows one stream at a time, the *current* one, and acts only on a
//! seq above the last it took from it; a new stream (the sender restarted) replaces the current
//! one, which is *retired* and never followed again. Every message must also be young: its
//! stamp, in the receiver's clock (through the sender's [`ClockOffset`]), at most `max_age`
//! before it arrived, and not after it by more than that either — a message whose age cannot be
//! told (no offset yet, no stream) is refused too.
//!
//! So a replay — the same bytes again, seconds or minutes later, from anywhere — never acts:
//! within its stream its seq was taken already; from a retired stream it is refused outright;
//! from a stream never seen it is too old. Pure: the caller passes the time and the offset.

use std::{collections::VecDeque, fmt, time::Duration};

use hitl_schemas::Header;

use crate::remote_clock::ClockOffset;

/// Streams remembered as retired: more than a sender restarts in one flight.
const RETIRED: usize = 32;

/// Why a message was not acted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stale {
    /// It names no stream (not sent by an SDK output).
    NoStream,
    /// The sender's clock has not answered yet, so the message's age is unknown.
    ClockUnknown,
    /// Older than the bound when it arrived, in ms (a replay, or a link that held it).
    TooOld { age_ms: i64 },
    /// Stamped after it arrived by more than the bound, in ms.
    FromTheFuture { ahead_ms: i64 },
    /// A seq of the current stream at or below the last one acted on: seen already.
    Repeated { seq: u64, last: u64 },
    /// A stream that another replaced.
    Retired { stream: u64 },
}

impl fmt::Display for Stale {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Stale::NoStream => write!(f, "it names no stream (not sent by an SDK output)"),
            Stale::ClockUnknown => write!(f, "the sender's clock has not answered yet"),
            Stale::TooOld { age_ms } => write!(f, "it is {age_ms} ms old"),
            Stale::FromTheFuture { ahead_ms } => {
                write!(f, "it is stamped {ahead_ms} ms after it arrived")
            }
            Stale::Repeated { seq, last } => {
                write!(f, "seq {seq} came already (the last acted on is {last})")
            }
            Stale::Retired { stream } => {
                write!(f, "its stream {stream:016x} was replaced by a newer one")
            }
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Current {
    stream: u64,
    last_seq: u64,
}

/// The rule, with what it remembers (see the module documentation).
#[derive(Debug, Clone)]
pub struct Freshness {
    max_age_ns: i128,
    current: Option<Current>,
    retired: VecDeque<u64>,
}

impl Freshness {
    /// Acts on messages at most `max_age` old (and no more than that ahead).
    pub fn new(max_age: Duration) -> Freshness {
        Freshness {
            max_age_ns: i128::try_from(max_age.as_nanos()).unwrap_or(i128::MAX),
            current: None,
            retired: VecDeque::new(),
        }
    }

    /// Whether to act on the message with `header`, received at `received_ns` (our clock) from
    /// a sender whose clock is `offset` from ours. `Ok` remembers it as acted on.
    pub fn check(
        &mut self,
        header: &Header,
        received_ns: u64,
        offset: Option<ClockOffset>,
    ) -> Result<(), Stale> {
        if header.stream == 0 {
            return Err(Stale::NoStream);
        }
        if self.retired.contains(&header.stream) {
            return Err(Stale::Retired {
                stream: header.stream,
            });
        }
        let offset = offset.ok_or(Stale::ClockUnknown)?;
        let age = offset.age_ns(header.stamp_ns, received_ns);
        // The estimate's error counts in the message's favour: a fresh command is never refused
        // for the uncertainty of the clocks.
        let slack = self.max_age_ns.saturating_add(i128::from(offset.error_ns));
        if age > slack {
            return Err(Stale::TooOld {
                age_ms: millis(age),
            });
        }
        if -age > slack {
            return Err(Stale::FromTheFuture {
                ahead_ms: millis(-age),
            });
        }
        match self.current {
            Some(current) if current.stream == header.stream && header.seq <= current.last_seq => {
                return Err(Stale::Repeated {
                    seq: header.seq,
                    last: current.last_seq,
                });
            }
            Some(current) if current.stream == header.stream => {}
            Some(current) => {
                self.retired.push_back(current.stream);
                if self.retired.len() > RETIRED {
                    self.retired.pop_front();
                }
            }
            None => {}
        }
        self.current = Some(Current {
            stream: header.stream,
            last_seq: header.seq,
        });
        Ok(())
    }

    /// The stream acted on now, if any.
    pub fn current_stream(&self) -> Option<u64> {
        self.current.map(|c| c.stream)
    }
}

fn millis(ns: i128) -> i64 {
    i64::try_from(ns / 1_000_000).unwrap_or(i64::MAX)
}

#[cfg(test)]
mod tests;
