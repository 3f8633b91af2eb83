//! A complete Rust operator: receives ticks, sends each with its count multiplied by `factor`.
//! Run it from a dataflow with `run: ./target/debug/examples/doubler` (docs/operators.md).

use hitl_schemas::Tick;
use hitl_sdk::{In, Node, NodeError, Out};

#[derive(serde::Deserialize, schemars::JsonSchema)]
struct Params {
    factor: u64,
}

const TICKS: In<Tick> = In::every("tick");
const DOUBLED: Out<Tick> = Out::new("tick");

fn main() -> Result<(), NodeError> {
    let node = Node::from_env()?;
    let params: Params = node.params()?;
    let mut ticks = node.input_for(TICKS)?;
    let mut doubled = node.output_for(DOUBLED)?;
    while let Some(tick) = ticks.recv()? {
        doubled.send(Tick {
            count: tick.count * params.factor,
            ..Tick::default()
        })?;
    }
    Ok(())
}
