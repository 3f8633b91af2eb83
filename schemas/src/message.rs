use schemars::JsonSchema;
use serde::{de::DeserializeOwned, Serialize};

use crate::{Chain, Header};

/// How the transport treats a message type, above all when a consumer's link is congested
/// (its queue full because that consumer stopped reading). Only [`Delivery::Reliable`] makes
/// the publisher wait; the others drop the message on that one link, after 1 ms, and the
/// consumer sees a gap in `header.seq` — so no consumer can stall the loop that publishes a
/// stream (the sim's physics, the arbiter's ticks).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Commands and control: high priority and sent at once (express); a congested link drops.
    Control,
    /// Large sensor data (images): above the other data; a congested link drops.
    Droppable,
    /// Periodic state and results (poses, vehicle states, features, actions, ticks): normal
    /// priority; a congested link drops, and the next one is fresher.
    Stream,
    /// Rare documents that must arrive whole (a model file, a policy's info): the publisher
    /// waits for room. Never for anything a control-path loop publishes.
    Reliable,
}

/// A message type that can travel between operators.
pub trait Message: Serialize + DeserializeOwned + JsonSchema + Send + 'static {
    /// The stable name of the type: the YAML's `type:`, the registry key, the Zenoh encoding schema.
    const TYPE_NAME: &'static str;
    /// Transport treatment of this type.
    const DELIVERY: Delivery = Delivery::Stream;
    /// The largest encoding a receiver decodes; a bigger one is refused unread. Decoding a
    /// megabyte of floats takes the receiver's loop milliseconds, so a peer sending a
    /// million-element human input could otherwise stall the control loop it feeds.
    const MAX_BYTES: usize = 1 << 20;

    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;

    /// The message's provenance, for a type on the way from a sensor to a command (see
    /// [`Chain`]); `None` for the others.
    fn chain(&self) -> Option<&Chain> {
        None
    }
    fn chain_mut(&mut self) -> Option<&mut Chain> {
        None
    }
}

/// Implements [`Message`] for a struct with a `header: Header` field (and, after `chained`, a
/// `chain: Chain` field).
macro_rules! message {
    (chained $ty:ident, $delivery:expr, $max_bytes:expr) => {
        impl $crate::Message for $ty {
            const TYPE_NAME: &'static str = stringify!($ty);
            const DELIVERY: $crate::Delivery = $delivery;
            const MAX_BYTES: usize = $max_bytes;
            fn header(&self) -> &$crate::Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut $crate::Header {
                &mut self.header
            }
            fn chain(&self) -> Option<&$crate::Chain> {
                Some(&self.chain)
            }
            fn chain_mut(&mut self) -> Option<&mut $crate::Chain> {
                Some(&mut self.chain)
            }
        }
    };
    ($ty:ident) => {
        $crate::message::message!($ty, $crate::Delivery::Stream);
    };
    ($ty:ident, $delivery:expr) => {
        $crate::message::message!($ty, $delivery, 1 << 20);
    };
    ($ty:ident, $delivery:expr, $max_bytes:expr) => {
        impl $crate::Message for $ty {
            const TYPE_NAME: &'static str = stringify!($ty);
            const DELIVERY: $crate::Delivery = $delivery;
            const MAX_BYTES: usize = $max_bytes;
            fn header(&self) -> &$crate::Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut $crate::Header {
                &mut self.header
            }
        }
    };
}
pub(crate) use message;
