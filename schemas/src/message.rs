use schemars::JsonSchema;
use serde::{de::DeserializeOwned, Serialize};

use crate::Header;

/// How the transport should treat a message type under congestion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Commands and control: high priority, sent at once, never silently dropped.
    Control,
    /// Large sensor data (images): may be dropped when the link is congested; the next is fresher.
    Droppable,
    /// Everything else: normal priority, blocks rather than drops.
    Reliable,
}

/// A message type that can travel between operators.
pub trait Message: Serialize + DeserializeOwned + JsonSchema + Send + 'static {
    /// The stable name of the type: the YAML's `type:`, the registry key, the Zenoh encoding schema.
    const TYPE_NAME: &'static str;
    /// Transport treatment of this type.
    const DELIVERY: Delivery = Delivery::Reliable;
    /// The largest encoding a receiver decodes; a bigger one is refused unread. Decoding a
    /// megabyte of floats takes the receiver's loop milliseconds, so a peer sending a
    /// million-element human input could otherwise stall the control loop it feeds.
    const MAX_BYTES: usize = 1 << 20;

    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

/// Implements [`Message`] for a struct with a `header: Header` field.
macro_rules! message {
    ($ty:ident) => {
        $crate::message::message!($ty, $crate::Delivery::Reliable);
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
