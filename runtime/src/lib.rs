#![doc = include_str!("../README.md")]

pub mod agent;
pub mod control;
pub mod keys;
pub mod kind;
pub mod launch;
pub mod sdk;
pub mod security;
pub mod spec;
pub mod wiring;
pub mod zenoh_config;

pub use kind::{builtin, BuiltinKind, Operator, OutputsError, PortSpec};
pub use sdk::{
    now_ns, Event, EventSender, Events, Input, InputMode, Node, NodeError, Output, Rate, Request,
    RunningFlag,
};
