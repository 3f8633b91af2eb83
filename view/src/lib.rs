#![doc = include_str!("../README.md")]

mod bridge;
mod error;
mod estop;
mod handshake;
mod hub;
mod mailbox;
mod peer;
mod server;
mod throttle;

pub use error::ViewError;
pub use handshake::SUBPROTOCOLS;
pub use server::{Options, View, DEFAULT_LISTEN};
pub use throttle::Throttle;
