//! `relay`: forwards every [`Tick`] it receives, carrying the ticker's count, under its own seq —
//! the example flow's middle hop, showing an operator that is both consumer and producer.

use std::{path::Path, time::Duration};

use hitl_schemas::Tick;
use hitl_sdk::{
    consumer_wait_param, In, Node, NodeError, Operator, Out, ParamsError, PortSpec,
    DEFAULT_CONSUMER_WAIT_S,
};
use schemars::JsonSchema;
use serde::Deserialize;

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Params {
    /// Subscribe upstream once a consumer listens downstream, waiting at most this long
    /// (seconds, under a day; default 10), so a finite source loses nothing here.
    pub wait_for_subscribers_s: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            wait_for_subscribers_s: DEFAULT_CONSUMER_WAIT_S,
        }
    }
}

pub struct Relay;

const TICKS: In<Tick> = In::every("tick");
const RELAYED: Out<Tick> = Out::new("tick");

impl Operator for Relay {
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Follows;
    const KIND: &'static str = "relay";
    const SUMMARY: &'static str = "forwards every tick it receives (example middle hop)";
    type Params = Params;
    /// How long to wait for a consumer downstream.
    type Config = Duration;

    fn inputs() -> Vec<PortSpec> {
        vec![TICKS.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![RELAYED.spec()]
    }

    fn configure(params: Params, _base: &Path) -> Result<Duration, ParamsError> {
        consumer_wait_param("wait_for_subscribers_s", params.wait_for_subscribers_s)
    }

    fn run(node: Node, wait: Duration) -> Result<(), NodeError> {
        let mut output = node.output_for(RELAYED)?;
        // Subscribe upstream only once downstream listens, so a finite source loses nothing
        // here; without a consumer it relays all the same (to whoever comes later).
        output.wait_for_consumer(wait)?;
        let mut input = node.input_for(TICKS)?;
        while let Some(tick) = input.recv()? {
            output.send(Tick {
                header: Default::default(),
                count: tick.count,
                payload: tick.payload,
            })?;
        }
        tracing::info!("relayed {} ticks", output.next_seq());
        Ok(())
    }
}
