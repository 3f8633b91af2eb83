//! One client's mail: the control messages it is owed, in order, and the latest message of
//! each channel it subscribed to — never a queue of them. The writer takes control messages
//! first, then the other channels, then images, oldest arrival first: a client slower than the
//! flow misses camera frames before anything else, and is told so ([`SLOW_STATUS_ID`]).

use std::{
    collections::{BTreeMap, HashMap, VecDeque},
    time::{Duration, Instant},
};

use foxglove::websocket::ws_protocol::server::{MessageData, Status};
use tokio_tungstenite::tungstenite::Message;

/// Control messages a client may owe before it is disconnected (it stopped reading long ago:
/// advertisements and statuses are few).
pub(crate) const CONTROL_LIMIT: usize = 1024;
/// The id of the status that says a client is too slow (Foxglove replaces it, not stacks it).
pub(crate) const SLOW_STATUS_ID: &str = "hitl-view/slow-client";
/// At most one slow-client status in this long.
const SLOW_STATUS_EVERY: Duration = Duration::from_secs(2);

/// A message waiting for a client: one per channel.
#[derive(Debug, Clone)]
pub(crate) struct Pending {
    pub(crate) log_time_ns: u64,
    pub(crate) data: bytes::Bytes,
    pub(crate) image: bool,
}

#[derive(Debug)]
struct Slot {
    subscription: u32,
    arrival: u64,
    pending: Pending,
}

/// What a client missed since it was last told.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Dropped {
    pub(crate) images: u64,
    pub(crate) other: u64,
}

#[derive(Debug, Default)]
pub(crate) struct Mailbox {
    control: VecDeque<Message>,
    /// subscription id → channel id, and back.
    subscriptions: HashMap<u32, u64>,
    by_channel: HashMap<u64, u32>,
    slots: BTreeMap<u64, Slot>,
    arrivals: u64,
    dropped: Dropped,
    warned: Option<Instant>,
    overflowed: bool,
}

impl Mailbox {
    /// Queues a control message; false (and the client must go) past [`CONTROL_LIMIT`].
    pub(crate) fn control(&mut self, message: Message) -> bool {
        if self.control.len() >= CONTROL_LIMIT {
            self.overflowed = true;
            return false;
        }
        self.control.push_back(message);
        true
    }

    pub(crate) fn overflowed(&self) -> bool {
        self.overflowed
    }

    /// Subscribes `subscription` to `channel`; an error names why not.
    pub(crate) fn subscribe(&mut self, subscription: u32, channel: u64) -> Result<(), String> {
        if self.subscriptions.contains_key(&subscription) {
            return Err(format!("subscription id {subscription} is already in use"));
        }
        if self.by_channel.contains_key(&channel) {
            return Err(format!("channel {channel} is already subscribed"));
        }
        self.subscriptions.insert(subscription, channel);
        self.by_channel.insert(channel, subscription);
        Ok(())
    }

    pub(crate) fn unsubscribe(&mut self, subscription: u32) {
        if let Some(channel) = self.subscriptions.remove(&subscription) {
            self.by_channel.remove(&channel);
            self.slots.remove(&channel);
        }
    }

    pub(crate) fn wants(&self, channel: u64) -> bool {
        self.by_channel.contains_key(&channel)
    }

    /// Offers the newest message of `channel`; it replaces one the client has not taken yet
    /// (counted as dropped). False when the client did not subscribe to the channel.
    pub(crate) fn offer(&mut self, channel: u64, pending: Pending, now: Instant) -> bool {
        let Some(&subscription) = self.by_channel.get(&channel) else {
            return false;
        };
        self.arrivals += 1;
        let image = pending.image;
        let slot = Slot {
            subscription,
            arrival: self.arrivals,
            pending,
        };
        if self.slots.insert(channel, slot).is_some() {
            match image {
                true => self.dropped.images += 1,
                false => self.dropped.other += 1,
            }
            self.warn_if_due(now);
        }
        true
    }

    /// The next message to send: control first, then the oldest non-image, then the oldest
    /// image.
    pub(crate) fn take(&mut self) -> Option<Message> {
        if let Some(message) = self.control.pop_front() {
            return Some(message);
        }
        let channel = self
            .slots
            .iter()
            .min_by_key(|(_, slot)| (slot.pending.image, slot.arrival))
            .map(|(channel, _)| *channel)?;
        let slot = self.slots.remove(&channel)?;
        let data = MessageData::new(
            slot.subscription,
            slot.pending.log_time_ns,
            &slot.pending.data[..],
        );
        Some(Message::from(&data))
    }

    /// Tells the client it is slow, at most once every [`SLOW_STATUS_EVERY`].
    fn warn_if_due(&mut self, now: Instant) {
        if self
            .warned
            .is_some_and(|at| now.saturating_duration_since(at) < SLOW_STATUS_EVERY)
        {
            return;
        }
        let Dropped { images, other } = std::mem::take(&mut self.dropped);
        let text = format!(
            "hitl-flow view: this client is slower than the flow: {images} camera frame(s) and \
             {other} other message(s) dropped since the last report; it gets the latest of each \
             channel, the other channels before images"
        );
        let status = Status::warning(text).with_id(SLOW_STATUS_ID);
        self.warned = Some(now);
        self.control(Message::from(&status));
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    fn pending(byte: u8, image: bool) -> Pending {
        Pending {
            log_time_ns: u64::from(byte),
            data: bytes::Bytes::from(vec![byte]),
            image,
        }
    }

    /// (subscription id, first data byte) of a MessageData frame.
    fn read(message: Message) -> (u32, u8) {
        let Message::Binary(frame) = message else {
            panic!("not binary: {message:?}")
        };
        assert_eq!(frame[0], 1, "opcode MessageData");
        let subscription = u32::from_le_bytes(frame[1..5].try_into().unwrap());
        (subscription, frame[13])
    }

    #[test]
    fn the_latest_of_each_channel_and_images_last() {
        let now = Instant::now();
        let mut mail = Mailbox::default();
        mail.subscribe(10, 1).unwrap(); // camera
        mail.subscribe(20, 2).unwrap(); // ticks
        assert!(mail.offer(1, pending(1, true), now));
        assert!(mail.offer(2, pending(2, false), now));
        assert!(mail.offer(2, pending(3, false), now));
        assert!(!mail.offer(3, pending(4, false), now), "not subscribed");
        // The tick replaced is reported; then the newest tick, then the camera.
        let Some(Message::Text(status)) = mail.take() else {
            panic!("no status")
        };
        assert!(status.contains(SLOW_STATUS_ID), "{status}");
        assert!(status.contains("1 other message"), "{status}");
        assert_eq!(read(mail.take().unwrap()), (20, 3));
        assert_eq!(read(mail.take().unwrap()), (10, 1));
        assert!(mail.take().is_none());
    }

    #[test]
    fn a_slow_client_is_told_once_a_period() {
        let start = Instant::now();
        let mut mail = Mailbox::default();
        mail.subscribe(1, 7).unwrap();
        for n in 0..10 {
            mail.offer(
                7,
                pending(n, true),
                start + Duration::from_millis(u64::from(n)),
            );
        }
        assert!(matches!(mail.take(), Some(Message::Text(_))));
        assert_eq!(read(mail.take().unwrap()), (1, 9));
        assert!(mail.take().is_none(), "one status only within the period");
        mail.offer(7, pending(20, true), start + Duration::from_secs(3));
        mail.offer(7, pending(21, true), start + Duration::from_secs(3));
        let Some(Message::Text(status)) = mail.take() else {
            panic!("no second status")
        };
        assert!(status.contains("9 camera frame(s)"), "{status}");
    }

    #[test]
    fn subscriptions_are_checked_and_undone() {
        let now = Instant::now();
        let mut mail = Mailbox::default();
        mail.subscribe(1, 7).unwrap();
        assert!(mail.subscribe(1, 8).is_err());
        assert!(mail.subscribe(2, 7).is_err());
        mail.offer(7, pending(1, false), now);
        mail.unsubscribe(1);
        assert!(!mail.wants(7));
        assert!(
            mail.take().is_none(),
            "an unsubscribed channel's message is gone"
        );
    }

    #[test]
    fn a_client_owing_too_many_control_messages_overflows() {
        let mut mail = Mailbox::default();
        for _ in 0..CONTROL_LIMIT {
            assert!(mail.control(Message::Text("x".into())));
        }
        assert!(!mail.control(Message::Text("x".into())));
        assert!(mail.overflowed());
    }
}
