#![doc = include_str!("../README.md")]
//!
//! What an operator author sees. Name each port once as a typed handle ([`In`], [`Out`]),
//! open a [`Node`], ask it for those inputs and outputs and the params, loop until
//! [`Node::is_running`] turns false.
//!
//! ```no_run
//! use hitl_sdk::{In, Node, NodeError, Out};
//! use hitl_schemas::Tick;
//!
//! const TICKS: In<Tick> = In::every("tick");
//! const DOUBLED: Out<Tick> = Out::new("tick");
//!
//! fn main() -> Result<(), NodeError> {
//!     let node = Node::from_env()?;
//!     let mut input = node.input_for(TICKS)?;
//!     let mut output = node.output_for(DOUBLED)?;
//!     while let Some(tick) = input.recv()? {
//!         output.send(Tick { count: tick.count * 2, ..Tick::default() })?;
//!     }
//!     Ok(())
//! }
//! ```

mod backoff;
mod clock;
pub mod control;
mod error;
mod events;
pub mod flow_time;
mod fresh;
mod fresh_input;
mod input;
pub mod keys;
mod kind;
mod live_params;
mod logging;
mod memory;
mod node;
mod output;
mod params;
mod payload;
pub mod port;
pub mod ports;
mod priority;
mod probation;
mod queue;
mod rejects;
mod remote_clock;
mod request;
mod settle;
mod shutdown;
mod stream_id;
pub mod wiring;
pub mod worker;
pub mod zenoh_config;

pub use backoff::{Backoff, Failed, BACKOFF_FIRST, BACKOFF_MAX};
pub use clock::{now, now_ns, wall_ns, Rate};
pub use error::NodeError;
pub use events::{Event, EventSender, Events, CHANNEL_CAPACITY, CONTROL_QUEUE};
pub use fresh::{Freshness, Stale};
pub use fresh_input::FreshInput;
pub use input::Input;
pub use kind::{builtin, BuiltinKind, ClockRole, Operator, OutputsError, PortSpec};
pub use live_params::{LiveParams, ParamSet, ParamsReply, SetParam};
pub use logging::{init_logging, Throttle};
pub use node::{Node, RunningFlag};
pub use output::{Barrier, Cause, Output, Sent};
pub use params::{
    consumer_wait_param, parse_params, range_param, rate_param, seconds_param, timeout_param,
    ParamsError, DEFAULT_CONSUMER_WAIT, DEFAULT_CONSUMER_WAIT_S,
};
pub use port::{In, Optional, Out, Required};
pub use priority::{is_real_time, leave_real_time};
pub use rejects::Rejects;
pub use remote_clock::{ClockOffset, RemoteClock};
pub use request::{Refusal, Request};
pub use stream_id::new_stream_id;
pub use wiring::InputMode;
