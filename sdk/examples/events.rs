//! An operator with several sources in one event loop: it relays ticks, reports a rate every
//! second, and answers `hitl-flow`-style control requests on `hitl/<flow>/@ctl/<op>/stats`.
//! Run it from a dataflow with `run: ./target/debug/examples/events` (docs/operators.md).

use std::time::Duration;

use hitl_schemas::Tick;
use hitl_sdk::{In, Node, NodeError, Out, Request};

const TICKS: In<Tick> = In::every("tick");
const RELAYED: Out<Tick> = Out::new("tick");

enum Ev {
    Tick(Tick),
    Report,
    Stats(Request),
}

fn main() -> Result<(), NodeError> {
    let node = Node::from_env()?;
    let mut relayed = node.output_for(RELAYED)?;
    let mut events = node.events::<Ev>();
    events.control("stats", Ev::Stats)?; // declared first: served first when several are ready
    events.on(TICKS, Ev::Tick)?;
    events.timer(Duration::from_secs(1), || Ev::Report)?;
    let (mut total, mut this_second) = (0u64, 0u64);
    while let Some(event) = events.next() {
        match event.value {
            Ev::Tick(tick) => {
                (total, this_second) = (total + 1, this_second + 1);
                relayed.send(Tick {
                    count: tick.count,
                    ..Tick::default()
                })?;
            }
            Ev::Report => {
                tracing::info!("{this_second} ticks/s, {total} in all");
                this_second = 0;
            }
            Ev::Stats(request) => request.reply(&serde_json::json!({ "ok": true, "ticks": total })),
        }
    }
    Ok(()) // shutdown was requested
}
