//! What every client sees: the channels found so far and the connected clients' mailboxes.
//! A channel is made from the first message of an output (its encoding names its schema), and
//! advertised to every client then; a new client is told of every channel made before it.

use std::{
    collections::HashMap,
    sync::{Arc, Mutex, MutexGuard},
    time::Instant,
};

use foxglove::websocket::ws_protocol::{
    schema::Schema,
    server::{advertise::Channel as Advertised, Advertise},
};
use hitl_recording::encode::{self, Topic};
use tokio_tungstenite::tungstenite::Message;

use crate::mailbox::{Mailbox, Pending};

/// One Foxglove channel: an output of the flow in one recorded schema.
#[derive(Debug)]
pub(crate) struct Channel {
    pub(crate) id: u64,
    pub(crate) topic: Topic,
    pub(crate) schema_name: String,
    schema: String,
    pub(crate) image: bool,
}

impl Channel {
    fn advertised(&self) -> Option<Advertised<'_>> {
        Advertised::builder(self.id, self.topic.topic.as_str(), "json")
            .with_schema(Schema::new(
                self.schema_name.as_str(),
                "jsonschema",
                self.schema.as_bytes(),
            ))
            .build()
            .ok()
    }
}

/// The recorded topic of `key`: `/operator/output`, as the recorder names it.
pub(crate) fn topic_of(key: &str, type_name: &str) -> Topic {
    let topic = match hitl_sdk::keys::parse_data(key) {
        Some((_, operator, output)) => format!("/{operator}/{output}"),
        None => format!("/{key}"),
    };
    let input = topic.trim_start_matches('/').to_owned();
    Topic::new(input, topic, key.to_owned(), type_name.to_owned())
}

/// A connected client.
#[derive(Debug, Default)]
pub(crate) struct Client {
    pub(crate) mail: Mutex<Mailbox>,
    pub(crate) wake: tokio::sync::Notify,
}

impl Client {
    pub(crate) fn mail(&self) -> MutexGuard<'_, Mailbox> {
        self.mail
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

#[derive(Debug, Default)]
struct State {
    channels: Vec<Arc<Channel>>,
    /// (Zenoh key, schema name) → index in `channels`.
    by_key: HashMap<(String, String), usize>,
    clients: Vec<Arc<Client>>,
}

#[derive(Debug, Default)]
pub(crate) struct Hub {
    state: Mutex<State>,
    /// The e-stop service, when the view was started with it.
    pub(crate) estop: Option<crate::estop::Estop>,
}

fn advertise<'a>(channels: impl IntoIterator<Item = &'a Arc<Channel>>) -> Message {
    let advertise = Advertise::new(channels.into_iter().filter_map(|c| c.advertised()));
    Message::from(&advertise)
}

impl Hub {
    pub(crate) fn new(estop: Option<crate::estop::Estop>) -> Hub {
        Hub {
            state: Mutex::default(),
            estop,
        }
    }

    fn state(&self) -> MutexGuard<'_, State> {
        self.state
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Registers a client, its first mail the server info and every channel so far.
    pub(crate) fn join(&self, server_info: Message) -> Arc<Client> {
        let client = Arc::new(Client::default());
        let mut state = self.state();
        {
            let mut mail = client.mail();
            mail.control(server_info);
            if let Some(services) = self.estop.as_ref().and_then(|_| crate::estop::advertise()) {
                mail.control(services);
            }
            if !state.channels.is_empty() {
                mail.control(advertise(&state.channels));
            }
        }
        state.clients.push(Arc::clone(&client));
        client.wake.notify_one();
        client
    }

    pub(crate) fn leave(&self, client: &Arc<Client>) {
        self.state().clients.retain(|c| !Arc::ptr_eq(c, client));
    }

    pub(crate) fn has_channel(&self, id: u64) -> bool {
        usize::try_from(id).is_ok_and(|index| index < self.state().channels.len())
    }

    /// The channel of `key` in `schema_name`, made and advertised if it is new.
    pub(crate) fn channel(
        &self,
        key: &str,
        type_name: &str,
        encoded: &encode::Encoded,
    ) -> Arc<Channel> {
        let mut state = self.state();
        let lookup = (key.to_owned(), encoded.schema_name.clone());
        if let Some(&index) = state.by_key.get(&lookup) {
            return Arc::clone(&state.channels[index]);
        }
        let channel = Arc::new(Channel {
            id: state.channels.len() as u64,
            topic: topic_of(key, type_name),
            schema_name: encoded.schema_name.clone(),
            schema: String::from_utf8_lossy(encoded.schema).into_owned(),
            image: encoded.schema_name == encode::RAW_IMAGE
                || encoded.schema_name == encode::COMPRESSED_IMAGE,
        });
        tracing::info!(
            "channel {} {} ({})",
            channel.id,
            channel.topic.topic,
            channel.schema_name
        );
        let index = state.channels.len();
        state.by_key.insert(lookup, index);
        state.channels.push(Arc::clone(&channel));
        let message = advertise([&channel]);
        for client in &state.clients {
            client.mail().control(message.clone());
            client.wake.notify_one();
        }
        channel
    }

    /// The channel already made for `key`, if any (its first schema).
    pub(crate) fn known(&self, key: &str) -> Option<Arc<Channel>> {
        let state = self.state();
        state
            .by_key
            .iter()
            .find(|((k, _), _)| k == key)
            .map(|(_, &index)| Arc::clone(&state.channels[index]))
    }

    /// Whether any client subscribed to channel `id`.
    pub(crate) fn wanted(&self, id: u64) -> bool {
        self.state().clients.iter().any(|c| c.mail().wants(id))
    }

    /// Hands the newest message of channel `id` to every client that subscribed to it.
    pub(crate) fn publish(&self, id: u64, pending: &Pending) {
        let now = Instant::now();
        for client in &self.state().clients {
            if client.mail().offer(id, pending.clone(), now) {
                client.wake.notify_one();
            }
        }
    }
}
