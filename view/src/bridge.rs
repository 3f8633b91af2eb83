//! From the flow to the hub. The Zenoh callback only keeps the newest sample of each output
//! (cheap, never blocks Zenoh); the encoder thread takes them, other outputs before images,
//! skips what no client subscribed to, and encodes the rest once for every client — with the
//! recorder's own encoding ([`Body::from_cbor`], [`Body::encode`]).

use std::{
    collections::{BTreeMap, HashSet},
    sync::{Arc, Condvar, Mutex, MutexGuard},
    time::{Instant, SystemTime, UNIX_EPOCH},
};

use hitl_recording::encode::{Body, Topic};
use hitl_sdk::keys;
use zenoh::{bytes::ZBytes, pubsub::Subscriber, Wait};

use crate::{hub::Hub, mailbox::Pending, throttle::Gate, ViewError};

struct Arrival {
    type_name: String,
    payload: ZBytes,
    received_ns: u64,
}

#[derive(Default)]
struct Slots {
    /// Zenoh key → its newest sample not encoded yet.
    latest: BTreeMap<String, Arrival>,
    closed: bool,
}

/// The newest sample of each output, between Zenoh and the encoder.
#[derive(Default)]
pub(crate) struct Inbox {
    slots: Mutex<Slots>,
    wake: Condvar,
}

impl Inbox {
    fn slots(&self) -> MutexGuard<'_, Slots> {
        self.slots
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    fn put(&self, key: String, arrival: Arrival) {
        self.slots().latest.insert(key, arrival);
        self.wake.notify_one();
    }

    /// Every waiting sample, once there is one; `None` once closed.
    fn take(&self) -> Option<BTreeMap<String, Arrival>> {
        let mut slots = self.slots();
        while slots.latest.is_empty() && !slots.closed {
            slots = self
                .wake
                .wait(slots)
                .unwrap_or_else(|poisoned| poisoned.into_inner());
        }
        match slots.closed {
            true => None,
            false => Some(std::mem::take(&mut slots.latest)),
        }
    }

    pub(crate) fn close(&self) {
        self.slots().closed = true;
        self.wake.notify_all();
    }
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Subscribes to every output of `flow` (`hitl/<flow>/**`: the control plane's `@` keys are
/// not matched).
pub(crate) fn subscribe(
    session: &zenoh::Session,
    flow: &str,
    inbox: Arc<Inbox>,
    gate: Gate,
) -> Result<Subscriber<()>, ViewError> {
    let open = gate.is_open();
    let gate = Mutex::new(gate);
    session
        .declare_subscriber(format!("{}/{flow}/**", keys::ROOT))
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let Some((_, operator, output)) = keys::parse_data(key) else {
                return;
            };
            let admitted = open
                || gate
                    .lock()
                    .map(|mut gate| gate.admit(&format!("{operator}/{output}"), Instant::now()))
                    .unwrap_or(true);
            if !admitted {
                return;
            }
            let encoding = sample.encoding().to_string();
            let Some((_, type_name)) = encoding.split_once(';') else {
                return;
            };
            let arrival = Arrival {
                type_name: type_name.to_owned(),
                payload: sample.payload().clone(),
                received_ns: now_ns(),
            };
            inbox.put(key.to_owned(), arrival);
        })
        .wait()
        .map_err(|e| ViewError::Subscribe {
            flow: flow.to_owned(),
            reason: e.to_string(),
        })
}

/// The encoder thread's loop, until the inbox closes.
pub(crate) fn encode_loop(inbox: &Inbox, hub: &Hub) {
    let mut unknown = HashSet::new();
    while let Some(batch) = inbox.take() {
        let (images, other): (Vec<_>, Vec<_>) =
            batch.into_iter().partition(|(_, a)| a.type_name == "Image");
        for (key, arrival) in other.into_iter().chain(images) {
            encode_one(hub, &key, &arrival, &mut unknown);
        }
    }
}

/// Encodes one sample for the clients that want it; `unknown` holds the outputs already warned
/// about (a type the registry does not know, or bytes that do not decode as it).
fn encode_one(hub: &Hub, key: &str, arrival: &Arrival, unknown: &mut HashSet<String>) {
    let known = hub.known(key);
    if known
        .as_ref()
        .is_some_and(|channel| !hub.wanted(channel.id))
    {
        return;
    }
    let bytes = arrival.payload.to_bytes();
    let body = match Body::from_cbor(&arrival.type_name, &bytes) {
        Some(Ok(body)) => body,
        Some(Err(error)) => {
            if unknown.insert(key.to_owned()) {
                tracing::warn!("{key}: not shown: {error} (said once per output)");
            }
            return;
        }
        None => {
            if unknown.insert(key.to_owned()) {
                tracing::warn!(
                    "{key}: type '{}' is not in the registry: not shown",
                    arrival.type_name
                );
            }
            return;
        }
    };
    let first;
    let topic: &Topic = match &known {
        Some(channel) => &channel.topic,
        None => {
            first = crate::hub::topic_of(key, &arrival.type_name);
            &first
        }
    };
    let encoded = match body.encode(topic) {
        Ok(encoded) => encoded,
        Err(error) => {
            tracing::debug!("{key}: cannot encode: {error}");
            return;
        }
    };
    let channel = match &known {
        Some(channel) if channel.schema_name == encoded.schema_name => Arc::clone(channel),
        _ => hub.channel(key, &arrival.type_name, &encoded),
    };
    let pending = Pending {
        log_time_ns: arrival.received_ns,
        image: channel.image,
        data: bytes::Bytes::from(encoded.data),
    };
    hub.publish(channel.id, &pending);
}
