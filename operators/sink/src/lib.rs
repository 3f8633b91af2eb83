//! `sink`: receives [`Tick`]s and checks that every one arrived, in order — the example flow's
//! checking end. With `expect: N` it exits successfully after N ticks, or fails on the first gap.

mod tally;

use std::{
    path::Path,
    time::{Duration, Instant},
};

use hitl_schemas::Tick;
use hitl_sdk::{seconds_param, In, Node, NodeError, Operator, ParamsError, PortSpec};
use schemars::JsonSchema;
use serde::Deserialize;

pub use tally::{Gap, Tally};

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Params {
    /// Exit successfully once this many ticks arrived in order.
    pub expect: Option<u64>,
    /// Exit with an error on a missing or out-of-order tick (else count and report them).
    pub fail_on_gap: bool,
    /// Seconds between progress lines, in [0, 86400).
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

/// Why the sink failed: what it checks did not hold.
#[derive(Debug, thiserror::Error)]
pub enum SinkError {
    #[error("gap after {after} ticks: {gap}")]
    Gap { after: u64, gap: Gap },
    #[error("{0} ticks arrived with a corrupt payload")]
    Corrupt(u64),
    #[error("stopped after {received} of {expect} expected ticks")]
    Stopped { received: u64, expect: u64 },
}

pub struct Sink;

/// The params, checked, and the report period they give.
pub struct Config {
    params: Params,
    report_every: Duration,
}

/// Every tick is accounted for, so a gap the sink reports must be a real loss (gap-free).
const TICKS: In<Tick> = In::every("tick").gapless();

impl Operator for Sink {
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Follows;
    const KIND: &'static str = "sink";
    const SUMMARY: &'static str = "checks that every tick arrives, in order (example checking end)";
    type Params = Params;
    type Config = Config;

    fn inputs() -> Vec<PortSpec> {
        vec![TICKS.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn configure(params: Params, _base: &Path) -> Result<Config, ParamsError> {
        let report_every = report_every(&params)?;
        Ok(Config {
            params,
            report_every,
        })
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        let Config {
            params,
            report_every,
        } = config;
        let mut input = node.input_for(TICKS)?;
        let mut tally = Tally::default();
        // wall clock: a progress line for the person watching
        let mut last_report = Instant::now();
        while let Some(tick) = input.recv()? {
            if let Some(gap) = tally.record(&tick) {
                if params.fail_on_gap {
                    let after = tally.received.saturating_sub(1);
                    return Err(NodeError::operator(SinkError::Gap { after, gap }));
                }
                tracing::warn!("gap: {gap}");
            }
            if last_report.elapsed() >= report_every {
                tracing::info!("received {} ticks, {} gaps", tally.received, tally.gaps);
                // wall clock: a progress line for the person watching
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
            return Err(NodeError::operator(SinkError::Corrupt(tally.corrupt)));
        }
        match params.expect {
            Some(expect) if tally.received < expect && !node.is_running() => {
                Err(NodeError::operator(SinkError::Stopped {
                    received: tally.received,
                    expect,
                }))
            }
            _ => Ok(()),
        }
    }
}

fn report_every(params: &Params) -> Result<Duration, ParamsError> {
    let day = Duration::ZERO..Duration::from_secs(86_400);
    seconds_param("report_every_s", params.report_every_s, day)
}

#[cfg(test)]
mod tests {
    use hitl_sdk::parse_params;
    use serde_json::json;

    use super::*;

    fn check(params: serde_json::Value) -> Result<(), ParamsError> {
        Sink::configure(parse_params(&params)?, Path::new(".")).map(drop)
    }

    #[test]
    fn report_every_s_is_checked() {
        check(json!({})).unwrap();
        check(json!({ "report_every_s": 0 })).unwrap();
        for bad in [json!(-1), json!(1e20), json!(86_400)] {
            let error = check(json!({ "report_every_s": bad })).unwrap_err();
            assert_eq!(error.path(), "report_every_s", "{bad}: {error}");
        }
    }
}
