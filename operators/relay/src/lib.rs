//! `relay`: forwards every [`Tick`] it receives, carrying the ticker's count, under its own seq —
//! the example flow's middle hop, showing an operator that is both consumer and producer.

use std::time::Duration;

use hitl_schemas::Tick;
use hitl_sdk::{In, Node, NodeError, Operator, Out, PortSpec};
use schemars::JsonSchema;
use serde::Deserialize;

#[derive(Debug, Default, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Params {}

pub struct Relay;

const TICKS: In<Tick> = In::every("tick");
const RELAYED: Out<Tick> = Out::new("tick");

impl Operator for Relay {
    const KIND: &'static str = "relay";
    const SUMMARY: &'static str = "forwards every tick it receives (example middle hop)";
    type Params = Params;

    fn inputs() -> Vec<PortSpec> {
        vec![TICKS.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![RELAYED.spec()]
    }

    fn run(node: Node, _params: Params) -> Result<(), NodeError> {
        let mut output = node.output_for(RELAYED)?;
        // Subscribe upstream only once downstream listens, so a finite source loses nothing here.
        output.wait_for_subscribers(Duration::from_secs(10))?;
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
