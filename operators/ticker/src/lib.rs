//! `ticker`: a source of numbered [`Tick`]s at a fixed rate — the example flow's first operator
//! and a load generator for benchmarks.

use std::time::Duration;

use hitl_runtime::{sdk::Rate, Node, NodeError, Operator, PortSpec};
use hitl_schemas::Tick;
use schemars::JsonSchema;
use serde::Deserialize;

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Params {
    /// Ticks per second.
    pub rate_hz: f64,
    /// Stop (successfully) after this many ticks; absent = run until stopped.
    pub count: Option<u64>,
    /// Bytes of payload in each tick (the count in its first 8 bytes).
    pub payload_bytes: usize,
    /// Wait at most this long for a subscriber before the first tick, so none is lost.
    pub wait_for_subscribers_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            rate_hz: 10.0,
            count: None,
            payload_bytes: 0,
            wait_for_subscribers_s: 10.0,
        }
    }
}

pub struct Ticker;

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

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::of::<Tick>("tick")]
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let mut rate = Rate::new(params.rate_hz).ok_or_else(|| {
            NodeError::Failed(format!("rate_hz must be positive, got {}", params.rate_hz))
        })?;
        let mut output = node.output::<Tick>("tick")?;
        let wait = Duration::try_from_secs_f64(params.wait_for_subscribers_s).unwrap_or_default();
        if !output.wait_for_subscribers(wait)? && node.is_running() {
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
            late += rate.sleep();
        }
        tracing::info!("sent {} ticks ({late} periods missed)", output.next_seq());
        Ok(())
    }
}
