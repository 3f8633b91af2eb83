use std::{
    marker::PhantomData,
    sync::Arc,
    time::{Duration, Instant},
};

use hitl_schemas::{Delivery, Message, Segment};
use zenoh::{
    bytes::{Encoding, ZBytes},
    pubsub::Publisher,
    qos::{CongestionControl, Priority},
    Session, Wait,
};

use crate::{now_ns, shutdown::Shutdown, NodeError, Throttle};

/// A typed output. [`Output::send`] numbers messages (`header.seq` from 0) and stamps them with
/// the current time when the operator left `stamp_ns` at 0.
///
/// Nothing non-finite leaves an operator: a message with a NaN or an infinity anywhere is not
/// published but counted and warned about (rate-limited, naming the field), and its seq is
/// used up, so receivers see the gap. Every receiver may therefore trust that floats from an
/// SDK operator are finite, whatever went wrong upstream.
pub struct Output<M> {
    name: String,
    publisher: Publisher<'static>,
    non_finite: Throttle,
    next_seq: u64,
    /// Encoded (non-blob) size of the previous message, to size the next encoding buffer.
    encoded_len: usize,
    shutdown: Arc<Shutdown>,
    _type: PhantomData<fn(M)>,
}

impl<M: Message> Output<M> {
    pub(crate) fn declare(
        session: &Session,
        name: &str,
        key: &str,
        shutdown: Arc<Shutdown>,
    ) -> Result<Self, NodeError> {
        let builder = session
            .declare_publisher(key.to_owned())
            .encoding(Encoding::APPLICATION_CBOR.with_schema(M::TYPE_NAME));
        // Only a rare document waits for a congested consumer (see `Delivery`): with Block, one
        // subscriber that stops reading (a paused `topic echo`, a starved recorder, any peer)
        // fills its link's queue and stalls the publishing loop — the sim's physics, the
        // arbiter's ticks — for up to Zenoh's 5 s before it drops the link. With Drop only that
        // consumer's link loses the message (after 1 ms), every other link gets it, and the
        // consumer sees the gap in `header.seq` (the recorder counts and reports it).
        let builder = match M::DELIVERY {
            Delivery::Control => builder
                .priority(Priority::InteractiveHigh)
                .express(true)
                .congestion_control(CongestionControl::Drop),
            Delivery::Droppable => builder
                .priority(Priority::DataHigh)
                .congestion_control(CongestionControl::Drop),
            Delivery::Stream => builder.congestion_control(CongestionControl::Drop),
            Delivery::Reliable => builder.congestion_control(CongestionControl::Block),
        };
        Ok(Output {
            name: name.to_owned(),
            publisher: builder.wait()?,
            non_finite: Throttle::default(),
            next_seq: 0,
            encoded_len: 64,
            shutdown,
            _type: PhantomData,
        })
    }

    /// Publishes `message`, setting its `seq` (and `stamp_ns` if it is 0). Returns the seq used.
    /// A message with a non-finite float is dropped instead (see [`Output`]).
    pub fn send(&mut self, mut message: M) -> Result<u64, NodeError> {
        let seq = self.next_seq;
        let header = message.header_mut();
        header.seq = seq;
        if header.stamp_ns == 0 {
            header.stamp_ns = now_ns();
        }
        if let Some(field) = hitl_schemas::first_non_finite(&message) {
            self.next_seq += 1;
            if let Some(count) = self.non_finite.hit() {
                tracing::warn!(
                    "output '{}': not sent, {} is not finite ({count} such so far)",
                    self.name,
                    field
                );
            }
            return Ok(seq);
        }
        // Large blobs (image pixels) go to Zenoh as their own buffers, not copied into the CBOR.
        let segments = hitl_schemas::encode_segments(&message, self.encoded_len)?;
        self.encoded_len = segments
            .iter()
            .map(|s| {
                if let Segment::Encoded(b) = s {
                    b.len()
                } else {
                    0
                }
            })
            .sum();
        let mut segments = segments.into_iter().map(to_zbytes);
        let payload = match (segments.next(), segments.next()) {
            (Some(only), None) => only,
            (first, second) => {
                let mut writer = ZBytes::writer();
                first
                    .into_iter()
                    .chain(second)
                    .chain(segments)
                    .for_each(|segment| writer.append(segment));
                writer.finish()
            }
        };
        self.publisher.put(payload).wait()?;
        self.next_seq += 1;
        Ok(seq)
    }

    /// The seq the next [`Self::send`] will use (= messages sent so far).
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// The start barrier: waits until this output has a consumer (a matching subscriber),
    /// shutdown is requested, or `bound` has passed, and says which. A source calls it before
    /// its first message so that a consumer started with the flow loses none; the bound comes
    /// from a param ([`crate::consumer_wait_param`]) or is [`crate::DEFAULT_CONSUMER_WAIT`].
    pub fn wait_for_consumer(&self, bound: Duration) -> Result<Barrier, NodeError> {
        // A bound too far to represent is no bound.
        let deadline = Instant::now().checked_add(bound);
        loop {
            if self.publisher.matching_status().wait()?.matching() {
                return Ok(Barrier::Consumer);
            }
            if self.shutdown.is_requested() {
                return Ok(Barrier::Shutdown);
            }
            if deadline.is_some_and(|deadline| Instant::now() >= deadline) {
                return Ok(Barrier::TimedOut);
            }
            // Polled: what is waited for is another process starting, beside which 5 ms is
            // noise.
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// [`Self::wait_for_consumer`] as a bool: whether a consumer came (for a tool that only
    /// probes; an operator wants to tell a timeout from a shutdown).
    pub fn wait_for_subscribers(&self, timeout: Duration) -> Result<bool, NodeError> {
        Ok(self.wait_for_consumer(timeout)? == Barrier::Consumer)
    }

    /// The output's name, as the operator declared it.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// How [`Output::wait_for_consumer`] ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Barrier {
    /// A consumer subscribes: what is sent now reaches it.
    Consumer,
    /// None came within the bound; what is sent goes to whoever subscribes later.
    TimedOut,
    /// Shutdown was requested while waiting.
    Shutdown,
}

/// A segment as a Zenoh buffer; neither kind is copied.
fn to_zbytes(segment: Segment) -> ZBytes {
    match segment {
        Segment::Encoded(bytes) => ZBytes::from(bytes),
        Segment::Shared(bytes) => ZBytes::from(bytes),
    }
}
