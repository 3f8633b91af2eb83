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

    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
}

/// Implements [`Message`] for a struct with a `header: Header` field.
macro_rules! message {
    ($ty:ident) => {
        $crate::message::message!($ty, $crate::Delivery::Reliable);
    };
    ($ty:ident, $delivery:expr) => {
        impl $crate::Message for $ty {
            const TYPE_NAME: &'static str = stringify!($ty);
            const DELIVERY: $crate::Delivery = $delivery;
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
