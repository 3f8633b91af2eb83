//! `sink`: receives [`Tick`]s and checks that every one arrived, in order — the example flow's
//! checking end. With `expect: N` it exits successfully after N ticks, or fails on the first gap.

use std::time::{Duration, Instant};

use hitl_runtime::{Node, NodeError, Operator, PortSpec};
use hitl_schemas::Tick;
use schemars::JsonSchema;
use serde::Deserialize;

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Params {
    /// Exit successfully once this many ticks arrived in order.
    pub expect: Option<u64>,
    /// Exit with an error on a missing or out-of-order tick (else count and report them).
    pub fail_on_gap: bool,
    /// Seconds between progress lines.
    pub report_every_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            expect: None,
            fail_on_gap: true,
            report_every_s: 1.0,
        }
    }
}

pub struct Sink;

/// What the sink has seen so far.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Tally {
    pub received: u64,
    pub gaps: u64,
    /// Ticks whose payload does not start with their count (see the ticker).
    pub corrupt: u64,
    pub payload_bytes: u64,
    next_count: u64,
    next_seq: Option<u64>,
}

impl Tally {
    /// Records `tick`; returns a description of the discontinuity, if any.
    pub fn record(&mut self, tick: &Tick) -> Option<String> {
        self.received += 1;
        self.payload_bytes += tick.payload.len() as u64;
        if tick
            .payload
            .get(..8)
            .is_some_and(|head| head != tick.count.to_le_bytes())
        {
            self.corrupt += 1;
        }
        let mut problem = None;
        if tick.count != self.next_count {
            problem = Some(format!(
                "expected count {}, got {}",
                self.next_count, tick.count
            ));
        } else if let Some(seq) = self.next_seq.filter(|seq| *seq != tick.header.seq) {
            problem = Some(format!("expected seq {seq}, got {}", tick.header.seq));
        }
        if problem.is_some() {
            self.gaps += 1;
        }
        self.next_count = tick.count + 1;
        self.next_seq = Some(tick.header.seq + 1);
        problem
    }
}

impl Operator for Sink {
    const KIND: &'static str = "sink";
    const SUMMARY: &'static str = "checks that every tick arrives, in order (example checking end)";
    type Params = Params;

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::of::<Tick>("tick").every()]
    }

    fn outputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let mut input = node.input::<Tick>("tick")?;
        let mut tally = Tally::default();
        let report_every =
            Duration::try_from_secs_f64(params.report_every_s).unwrap_or(Duration::from_secs(1));
        let mut last_report = Instant::now();
        while let Some(tick) = input.recv()? {
            if let Some(problem) = tally.record(&tick) {
                if params.fail_on_gap {
                    return Err(NodeError::Failed(format!(
                        "gap after {} ticks: {problem}",
                        tally.received - 1
                    )));
                }
                tracing::warn!("gap: {problem}");
            }
            if last_report.elapsed() >= report_every {
                tracing::info!("received {} ticks, {} gaps", tally.received, tally.gaps);
                last_report = Instant::now();
            }
            if params.expect.is_some_and(|expect| tally.received >= expect) {
                break;
            }
        }
        tracing::info!(
            "done: received {} ticks in order, {} gaps, {} undecodable, {} corrupt, {} payload bytes",
            tally.received,
            tally.gaps,
            input.decode_errors(),
            tally.corrupt,
            tally.payload_bytes
        );
        if tally.corrupt > 0 {
            return Err(NodeError::Failed(format!(
                "{} ticks arrived with a corrupt payload",
                tally.corrupt
            )));
        }
        match params.expect {
            Some(expect) if tally.received < expect && !node.is_running() => {
                Err(NodeError::Failed(format!(
                    "stopped after {} of {expect} expected ticks",
                    tally.received
                )))
            }
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tick(count: u64, seq: u64) -> Tick {
        Tick {
            header: hitl_schemas::Header { seq, stamp_ns: 1 },
            count,
            payload: Default::default(),
        }
    }

    #[test]
    fn in_order_ticks_have_no_gaps_and_a_skip_is_one() {
        let mut tally = Tally::default();
        assert!(tally.record(&tick(0, 5)).is_none());
        assert!(tally.record(&tick(1, 6)).is_none());
        assert!(tally
            .record(&tick(3, 7))
            .unwrap()
            .contains("expected count 2"));
        assert!(tally
            .record(&tick(4, 9))
            .unwrap()
            .contains("expected seq 8"));
        assert_eq!(tally.gaps, 2);

        assert_eq!(tally.received, 4);
        assert_eq!(tally.corrupt, 0);
        let mut payload = 4u64.to_le_bytes().to_vec();
        payload.extend([0; 100]);
        tally.record(&Tick {
            payload: payload.into(),
            ..tick(5, 10)
        });
        assert_eq!(tally.corrupt, 1, "count 5 with a payload stamped 4");
    }
}
