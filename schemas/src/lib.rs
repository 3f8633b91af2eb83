#![doc = include_str!("../README.md")]

mod blob;
mod codec;
mod header;
mod message;
mod msg;
pub mod registry;

pub use blob::{Blob, Segment, SHARE_THRESHOLD_BYTES};
pub use codec::{decode, decode_parts, encode, encode_segments, DecodeError, EncodeError};
pub use header::Header;
pub use message::{Delivery, Message};
pub use msg::*;
