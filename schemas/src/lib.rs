#![doc = include_str!("../README.md")]

mod blob;
mod codec;
mod finite;
mod header;
mod lenient;
mod message;
mod msg;
mod provenance;
pub mod registry;

pub use blob::{Blob, Segment, SHARE_THRESHOLD_BYTES};
pub use codec::{decode, decode_parts, encode, encode_segments, DecodeError, EncodeError};
pub use finite::first_non_finite;
pub use header::Header;
pub use message::{Delivery, Message};
pub use msg::*;
pub use provenance::{Chain, Hop, Stage};
