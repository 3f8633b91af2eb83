use std::{
    marker::PhantomData,
    sync::Arc,
    time::{Duration, Instant},
};

use hitl_schemas::{Chain, Delivery, Hop, Message, Segment};
use zenoh::{
    bytes::{Encoding, ZBytes},
    pubsub::Publisher,
    qos::{CongestionControl, Priority},
    Session, Wait,
};

use crate::{now_ns, shutdown::Shutdown, NodeError, Throttle};

/// A typed output. [`Output::send`] numbers messages (`header.seq` from 0), names the output's
/// stream (`header.stream`, drawn when the output is declared) and stamps them with the current
/// time when the operator left `stamp_ns` at 0.
///
/// Nothing non-finite leaves an operator: a message with a NaN or an infinity anywhere is not
/// published but counted and warned about (rate-limited, naming the field), and its seq is
/// used up, so receivers see the gap. Every receiver may therefore trust that floats from an
/// SDK operator are finite, whatever went wrong upstream.
pub struct Output<M> {
    name: String,
    /// The operator's name, for the hop it adds to a chained message.
    operator: String,
    publisher: Publisher<'static>,
    non_finite: Throttle,
    next_seq: u64,
    /// This output's stream id, in every message's header (see [`hitl_schemas::Header`]).
    stream: u64,
    /// Encoded (non-blob) size of the previous message, to size the next encoding buffer.
    encoded_len: usize,
    shutdown: Arc<Shutdown>,
    _type: PhantomData<fn(M)>,
}

/// What a message to send was computed from, for its provenance (see [`Output::send_from`]).
///
/// (docs/operators.md shows this example; a test keeps the two equal.)
///
/// ```no_run
/// use hitl_schemas::{Features, Image};
/// use hitl_sdk::{Cause, Node, NodeError};
///
/// fn run(node: Node) -> Result<(), NodeError> {
///     let mut images = node.input::<Image>("image")?;
///     let mut features = node.output::<Features>("features")?;
///     while let Some(event) = images.next_event() {
///         let computed = Features {
///             valid: event.value.width > 0,
///             ..Features::default()
///         };
///         // The image's chain, then this operator's hop: received then, sent now.
///         features.send_from(Cause::of(&event.value, event.received_ns), computed)?;
///     }
///     Ok(())
/// }
/// ```
#[derive(Debug, Clone)]
pub enum Cause {
    /// Nothing that came in: the message starts a chain (a sensor's frame, a stick, a
    /// scripted command) or keeps the one it carries.
    Origin,
    /// A message that arrived at `received_ns`, with its chain.
    Message { chain: Chain, received_ns: u64 },
}

impl Cause {
    /// `upstream`, received at `received_ns`: its chain, or one that starts at its stamp when
    /// its type carries none.
    pub fn of<U: Message>(upstream: &U, received_ns: u64) -> Cause {
        let chain = match upstream.chain() {
            Some(chain) => chain.clone(),
            None => Chain::starting(upstream.header().stamp_ns),
        };
        Cause::Message { chain, received_ns }
    }
}

/// What [`Output::send_from`] sent: the seq, and the chain the message carried (empty for a
/// type without provenance, or a message not sent because it was not finite).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Sent {
    pub seq: u64,
    pub chain: Chain,
}

impl<M: Message> Output<M> {
    pub(crate) fn declare(
        session: &Session,
        operator: &str,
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
            operator: operator.to_owned(),
            publisher: builder.wait()?,
            non_finite: Throttle::default(),
            next_seq: 0,
            stream: crate::stream_id::new_stream_id(),
            encoded_len: 64,
            shutdown,
            _type: PhantomData,
        })
    }

    /// Publishes `message`, setting its `seq` (and `stamp_ns` if it is 0). Returns the seq used.
    /// A message with a non-finite float is dropped instead (see [`Output`]). A chained message
    /// (one with provenance, see [`hitl_schemas::Chain`]) keeps the chain it carries, or starts
    /// one at its stamp, and gets this operator's hop; for one computed from a message that
    /// came in, [`Self::send_from`] carries that message's chain on.
    pub fn send(&mut self, message: M) -> Result<u64, NodeError> {
        self.send_from(Cause::Origin, message).map(|sent| sent.seq)
    }

    /// Publishes `message`, computed from `cause`: its chain is the cause's chain followed by
    /// this operator's hop (the cause's receipt, now). Returns the seq and the chain as sent.
    pub fn send_from(&mut self, cause: Cause, mut message: M) -> Result<Sent, NodeError> {
        let seq = self.next_seq;
        let header = message.header_mut();
        header.seq = seq;
        header.stream = self.stream;
        if header.stamp_ns == 0 {
            header.stamp_ns = now_ns();
        }
        let stamp_ns = header.stamp_ns;
        let chain = message.chain_mut().map(|chain| {
            let (upstream, received_ns) = match cause {
                Cause::Origin if chain.hops.is_empty() => (Chain::starting(stamp_ns), 0),
                Cause::Origin => (std::mem::take(chain), 0),
                Cause::Message { chain, received_ns } => (chain, received_ns),
            };
            *chain = upstream.extended(Hop {
                operator: self.operator.clone(),
                seq,
                received_ns,
                sent_ns: now_ns(),
            });
            chain.clone()
        });
        if let Some(field) = hitl_schemas::first_non_finite(&message) {
            self.next_seq += 1;
            if let Some(count) = self.non_finite.hit() {
                tracing::warn!(
                    "output '{}': not sent, {} is not finite ({count} such so far)",
                    self.name,
                    field
                );
            }
            return Ok(Sent {
                seq,
                chain: Chain::default(),
            });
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
        if let Some(flow) = crate::flow_time::get() {
            flow.sent.sending(self.publisher.key_expr().as_str());
        }
        self.publisher.put(payload).wait()?;
        self.next_seq += 1;
        Ok(Sent {
            seq,
            chain: chain.unwrap_or_default(),
        })
    }

    /// The stream id every message of this output carries (`header.stream`).
    pub fn stream(&self) -> u64 {
        self.stream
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
