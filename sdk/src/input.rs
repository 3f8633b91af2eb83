use std::time::Duration;

use crate::{Events, NodeError};
use hitl_schemas::Message;

/// A typed input read on its own: an [`Events`] loop with this one source. Messages that fail
/// to decode are counted and logged, never returned. Shutdown ends a blocking wait at once.
pub struct Input<M> {
    events: Events<M>,
}

impl<M: Message + Send + 'static> Input<M> {
    pub(crate) fn declare(
        mut events: Events<M>,
        name: &str,
        gapless: bool,
    ) -> Result<Self, NodeError> {
        if gapless {
            events.input_gapless(name, |m: M| m)?;
        } else {
            events.input(name, |m: M| m)?;
        }
        Ok(Input { events })
    }

    /// Waits for the next message until shutdown is requested (`Ok(None)`).
    pub fn recv(&mut self) -> Result<Option<M>, NodeError> {
        Ok(self.events.next().map(|e| e.value))
    }

    /// Waits at most `timeout` for the next message.
    pub fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<M>, NodeError> {
        Ok(self.events.next_timeout(timeout).map(|e| e.value))
    }

    /// The next message if one is waiting.
    pub fn try_recv(&mut self) -> Result<Option<M>, NodeError> {
        Ok(self.events.try_next().map(|e| e.value))
    }

    /// Messages that arrived but could not be decoded as `M`.
    pub fn decode_errors(&self) -> u64 {
        self.events.decode_errors()
    }

    /// The next message with the time it arrived, until shutdown.
    pub fn next_event(&mut self) -> Option<crate::Event<M>> {
        self.events.next()
    }
}
