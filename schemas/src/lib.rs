#![doc = include_str!("../README.md")]

mod codec;
mod header;
mod message;
mod msg;
pub mod registry;

pub use codec::{decode, decode_from_reader, encode, encode_into, DecodeError, EncodeError};
pub use header::Header;
pub use message::{Delivery, Message};
pub use msg::*;
