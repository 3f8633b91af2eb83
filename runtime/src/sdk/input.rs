use std::time::Duration;

use hitl_schemas::Message;
use serde::{Deserialize, Serialize};

use crate::sdk::{Events, NodeError};

/// How an input buffers messages the operator has not read yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum InputMode {
    /// Keep only the newest message: control inputs and images, where old data is worse than none.
    Latest,
    /// Keep every message, in order, up to the queue length (recorders, counters).
    Every,
}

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
    pub fn next_event(&mut self) -> Option<crate::sdk::Event<M>> {
        self.events.next()
    }
}
