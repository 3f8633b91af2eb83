use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Blob, Header};

/// A counter: the example flow's payload (ticker → relay → sink), also used by benchmarks.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Tick {
    pub header: Header,
    /// The ticker's count, carried unchanged through relays so the sink can check end to end.
    pub count: u64,
    /// Opaque padding (benchmarks vary it); empty in the example flow.
    #[serde(default)]
    pub payload: Blob,
}
// The ticker pads up to 256 MiB (its `payload_bytes`).
message!(Tick, crate::Delivery::Reliable, 512 << 20);
