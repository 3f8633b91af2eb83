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
    /// The stream the message belongs to: one output of one run of its operator, a random
    /// number the SDK draws when the output is declared (0: not sent by an SDK output, or
    /// recorded before streams existed). With `seq` it names a message uniquely, which is how a
    /// receiver that must not act twice on one command tells a replay from a new command.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stream: u64,
}

fn is_zero(stream: &u64) -> bool {
    *stream == 0
}
