use std::{
    marker::PhantomData,
    sync::{
        atomic::{AtomicBool, Ordering},
        Arc,
    },
    time::{Duration, Instant},
};

use hitl_schemas::Message;
use serde::{Deserialize, Serialize};
use zenoh::{
    handlers::{FifoChannelHandler, RingChannel, RingChannelHandler},
    pubsub::Subscriber,
    sample::Sample,
    Session, Wait,
};

use crate::{sdk::NodeError, wiring::InputWiring};

/// How an input buffers messages the operator has not read yet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum InputMode {
    /// Keep only the newest message: control inputs and images, where old data is worse than none.
    Latest,
    /// Keep every message, in order, up to the queue length (recorders, counters).
    Every,
}

enum Queue {
    Latest(Subscriber<RingChannelHandler<Sample>>),
    Every(Subscriber<FifoChannelHandler<Sample>>),
}

/// A typed input. Messages that fail to decode are counted and logged, never returned.
pub struct Input<M> {
    name: String,
    queue: Queue,
    shutdown: Arc<AtomicBool>,
    decode_errors: u64,
    _type: PhantomData<fn() -> M>,
}

/// How often a blocking [`Input::recv`] looks at the shutdown flag.
const SHUTDOWN_POLL: Duration = Duration::from_millis(50);

impl<M: Message> Input<M> {
    pub(crate) fn declare(
        session: &Session,
        name: &str,
        wiring: &InputWiring,
        shutdown: Arc<AtomicBool>,
    ) -> Result<Self, NodeError> {
        let builder = session.declare_subscriber(wiring.key.clone());
        let queue = match wiring.mode {
            InputMode::Latest => Queue::Latest(builder.with(RingChannel::new(1)).wait()?),
            InputMode::Every => Queue::Every(
                builder
                    .with(zenoh::handlers::FifoChannel::new(wiring.queue.max(1)))
                    .wait()?,
            ),
        };
        Ok(Input {
            name: name.into(),
            queue,
            shutdown,
            decode_errors: 0,
            _type: PhantomData,
        })
    }

    /// Waits for the next message until shutdown is requested (`Ok(None)`).
    pub fn recv(&mut self) -> Result<Option<M>, NodeError> {
        while !self.shutdown.load(Ordering::Relaxed) {
            if let Some(message) = self.recv_timeout(SHUTDOWN_POLL)? {
                return Ok(Some(message));
            }
        }
        Ok(None)
    }

    /// Waits at most `timeout` for the next message.
    pub fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<M>, NodeError> {
        let deadline = Instant::now() + timeout;
        loop {
            let sample = match &self.queue {
                Queue::Latest(sub) => sub.recv_deadline(deadline)?,
                Queue::Every(sub) => sub.recv_deadline(deadline)?,
            };
            let Some(sample) = sample else {
                return Ok(None);
            };
            if let Some(message) = self.decode(&sample) {
                return Ok(Some(message));
            }
        }
    }

    /// The next message if one is waiting.
    pub fn try_recv(&mut self) -> Result<Option<M>, NodeError> {
        loop {
            let sample = match &self.queue {
                Queue::Latest(sub) => sub.try_recv()?,
                Queue::Every(sub) => sub.try_recv()?,
            };
            let Some(sample) = sample else {
                return Ok(None);
            };
            if let Some(message) = self.decode(&sample) {
                return Ok(Some(message));
            }
        }
    }

    /// Messages that arrived but could not be decoded as `M`.
    pub fn decode_errors(&self) -> u64 {
        self.decode_errors
    }

    fn decode(&mut self, sample: &Sample) -> Option<M> {
        match super::payload::decode::<M>(sample.payload()) {
            Ok(message) => Some(message),
            Err(error) => {
                self.decode_errors += 1;
                tracing::warn!(
                    "input '{}' from {}: dropped undecodable message ({} so far): {error}",
                    self.name,
                    sample.key_expr(),
                    self.decode_errors
                );
                None
            }
        }
    }
}
