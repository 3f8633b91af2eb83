use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The first field of every message.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
pub struct Header {
    /// Sequence number per output, from 0, set by the SDK on send. A gap means a lost message.
    pub seq: u64,
    /// Time of validity at the source (when the image was exposed, not when it was sent),
    /// nanoseconds since the Unix epoch.
    pub stamp_ns: u64,
}
