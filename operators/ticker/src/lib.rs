//! `ticker`: a source of numbered [`Tick`]s at a fixed rate — the example flow's first operator
//! and a load generator for benchmarks.

use std::{path::Path, time::Duration};

use hitl_schemas::Tick;
use hitl_sdk::{
    consumer_wait_param, rate_param, Barrier, Node, NodeError, Operator, Out, ParamsError,
    PortSpec, Rate, DEFAULT_CONSUMER_WAIT_S,
};
use schemars::JsonSchema;
use serde::Deserialize;

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Params {
    /// Ticks per second, in (0, 100000].
    pub rate_hz: f64,
    /// Stop (successfully) after this many ticks; absent = run until stopped.
    pub count: Option<u64>,
    /// Bytes of payload in each tick (the count in its first 8 bytes), at most 256 MiB.
    pub payload_bytes: usize,
    /// Wait at most this long (seconds, under a day; default 10) for a subscriber before the
    /// first tick, so none is lost.
    pub wait_for_subscribers_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            rate_hz: 10.0,
            count: None,
            payload_bytes: 0,
            wait_for_subscribers_s: DEFAULT_CONSUMER_WAIT_S,
        }
    }
}

pub struct Ticker;

/// The params, checked, with what they convert to.
pub struct Config {
    params: Params,
    /// Made just before `run` (as it always was: the wait for a subscriber counts as late).
    rate: Rate,
    wait: Duration,
}

const TICK: Out<Tick> = Out::new("tick");

/// Fastest tick rate: the loop sleeps between ticks, and beyond this the sleep is noise.
const MAX_RATE_HZ: f64 = 100_000.0;

/// Largest payload: one is allocated per tick; beyond this the machine's memory is being
/// tested, not the flow.
const MAX_PAYLOAD_BYTES: usize = 256 << 20;

fn rate(params: &Params) -> Result<Rate, ParamsError> {
    let invalid = |message| ParamsError::Invalid {
        path: "rate_hz".into(),
        message,
    };
    rate_param("rate_hz", params.rate_hz, MAX_RATE_HZ)?;
    // The same conversion rate_param just accepted, so this never refuses.
    Rate::new(params.rate_hz).ok_or_else(|| invalid(format!("{} is no rate", params.rate_hz)))
}

fn wait_for_subscribers(params: &Params) -> Result<Duration, ParamsError> {
    consumer_wait_param("wait_for_subscribers_s", params.wait_for_subscribers_s)
}

/// A fresh payload per tick, as a camera makes a fresh frame: zeros, with the count in the first
/// 8 bytes (little endian) when there is room, so a sink can tell a corrupted payload.
fn stamped_payload(count: u64, len: usize) -> hitl_schemas::Blob {
    let mut bytes = vec![0u8; len];
    if let Some(head) = bytes.get_mut(..8) {
        head.copy_from_slice(&count.to_le_bytes());
    }
    bytes.into()
}

impl Operator for Ticker {
    const KIND: &'static str = "ticker";
    const SUMMARY: &'static str = "numbered ticks at a fixed rate (example source, load generator)";
    type Params = Params;
    type Config = Config;

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![TICK.spec()]
    }

    fn configure(params: Params, _base: &Path) -> Result<Config, ParamsError> {
        let rate = rate(&params)?;
        let wait = wait_for_subscribers(&params)?;
        if params.payload_bytes > MAX_PAYLOAD_BYTES {
            return Err(ParamsError::Invalid {
                path: "payload_bytes".into(),
                message: format!(
                    "must be at most {MAX_PAYLOAD_BYTES} (256 MiB), got {}",
                    params.payload_bytes
                ),
            });
        }
        Ok(Config { params, rate, wait })
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        let Config {
            params,
            mut rate,
            wait,
        } = config;
        let mut output = node.output_for(TICK)?;
        if output.wait_for_consumer(wait)? == Barrier::TimedOut {
            tracing::warn!("no subscriber after {wait:?}; ticking anyway");
        }
        let mut late = 0u64;
        tracing::info!(
            "ticking at {} Hz{}",
            params.rate_hz,
            params
                .count
                .map_or(String::new(), |c| format!(", {c} ticks"))
        );
        while node.is_running() && params.count.is_none_or(|count| output.next_seq() < count) {
            let count = output.next_seq();
            output.send(Tick {
                count,
                payload: stamped_payload(count, params.payload_bytes),
                ..Tick::default()
            })?;
            late = late.saturating_add(rate.sleep());
        }
        tracing::info!("sent {} ticks ({late} periods missed)", output.next_seq());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use hitl_sdk::parse_params;
    use serde_json::json;

    use super::*;

    fn check(params: serde_json::Value) -> Result<(), ParamsError> {
        Ticker::configure(parse_params(&params)?, Path::new(".")).map(drop)
    }

    #[test]
    fn every_range_rule_names_its_param() {
        check(json!({})).unwrap();
        check(
            json!({ "rate_hz": 100000, "payload_bytes": 268435456, "wait_for_subscribers_s": 0 }),
        )
        .unwrap();
        for (params, path) in [
            (json!({ "rate_hz": 0 }), "rate_hz"),
            (json!({ "rate_hz": -1 }), "rate_hz"),
            (json!({ "rate_hz": 1e-30 }), "rate_hz"),
            (json!({ "rate_hz": 100001 }), "rate_hz"),
            (json!({ "payload_bytes": 268435457u64 }), "payload_bytes"),
            (
                json!({ "wait_for_subscribers_s": -1 }),
                "wait_for_subscribers_s",
            ),
            (
                json!({ "wait_for_subscribers_s": 1e20 }),
                "wait_for_subscribers_s",
            ),
        ] {
            let error = check(params.clone()).unwrap_err();
            assert_eq!(error.path(), path, "{params}: {error}");
        }
    }

    #[test]
    fn the_payload_carries_the_count_when_there_is_room() {
        assert_eq!(stamped_payload(7, 0).len(), 0);
        assert_eq!(&stamped_payload(7, 3)[..], &[0, 0, 0]);
        assert_eq!(stamped_payload(u64::MAX, 10)[..8], u64::MAX.to_le_bytes());
    }
}
