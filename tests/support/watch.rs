//! A typed subscription to one data key of a running flow, with a "wait until" that fails with
//! the last message seen: tests wait for what the vehicle reports, not for time to pass.

use std::time::{Duration, Instant};

use hitl_schemas::Message;
use zenoh::{handlers::FifoChannelHandler, pubsub::Subscriber, sample::Sample, Session, Wait};

pub struct Watch<M> {
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    _type: std::marker::PhantomData<M>,
}

impl<M: Message + std::fmt::Debug> Watch<M> {
    pub fn new(session: &Session, key: String) -> Self {
        Watch {
            subscriber: session.declare_subscriber(key).wait().unwrap(),
            _type: std::marker::PhantomData,
        }
    }

    /// The first message for which `want` holds, and when it came; panics after `timeout`.
    pub fn until(&self, what: &str, timeout: Duration, want: impl Fn(&M) -> bool) -> (M, Instant) {
        let deadline = Instant::now() + timeout;
        let mut last = None;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let Ok(Some(sample)) = self.subscriber.recv_timeout(left) else {
                panic!("never {what} within {timeout:?}; last: {last:?}");
            };
            let at = Instant::now();
            let message: M = hitl_schemas::decode(&sample.payload().to_bytes()).unwrap();
            if want(&message) {
                return (message, at);
            }
            last = Some(message);
        }
    }
}
