//! A complete Rust operator: receives ticks, sends each with its count multiplied by `factor`.
//! Run it from a dataflow with `run: ./target/debug/examples/doubler` (docs/operators.md).

use hitl_schemas::Tick;
use hitl_sdk::{Node, NodeError};

#[derive(serde::Deserialize, schemars::JsonSchema)]
struct Params {
    factor: u64,
}

fn main() -> Result<(), NodeError> {
    let node = Node::from_env()?;
    let params: Params = node.params()?;
    let mut ticks = node.input::<Tick>("tick")?;
    let mut doubled = node.output::<Tick>("tick")?;
    while let Some(tick) = ticks.recv()? {
        doubled.send(Tick {
            count: tick.count * params.factor,
            ..Tick::default()
        })?;
    }
    Ok(())
}
