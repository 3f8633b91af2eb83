//! A control request (`hitl/<flow>/@ctl/<operator>/<verb>`) as an event: its payload, and a
//! typed reply the SDK encodes, so no operator builds queryables or JSON by hand.

use serde::{de::DeserializeOwned, Serialize};
use zenoh::{query::Query, Wait};

/// One request to a control verb the operator declared with [`crate::Events::control`].
/// Reply with [`Request::reply`]; a request dropped unanswered ends the asker's wait empty.
pub struct Request {
    query: Query,
    verb: String,
    /// The verb's own key (`hitl/<flow>/@ctl/<operator>/<verb>`): replies go there, so an asker
    /// who used a wildcard (`hitl-flow estop` asks `@ctl/*/estop`) learns who answered.
    key: String,
}

impl std::fmt::Debug for Request {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Request")
            .field("key", &self.query.key_expr().as_str())
            .field("verb", &self.verb)
            .finish()
    }
}

/// What a verb answers when it cannot do what was asked.
#[derive(Debug, Clone, Serialize)]
pub struct Refusal {
    pub ok: bool,
    pub message: String,
}

impl Request {
    pub(crate) fn new(query: Query, verb: String, key: String) -> Self {
        Request { query, verb, key }
    }

    /// The verb asked, as declared (`"estop"`, `"policy/load"`).
    pub fn verb(&self) -> &str {
        &self.verb
    }

    /// The request's payload bytes (empty when it had none).
    pub fn payload(&self) -> Vec<u8> {
        self.query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default()
    }

    /// The payload as JSON of type `T`; an empty payload reads as `null` (so `Option` and
    /// `#[serde(default)]` types accept a bare request).
    pub fn json<T: DeserializeOwned>(&self) -> Result<T, serde_json::Error> {
        let bytes = self.payload();
        if bytes.is_empty() {
            serde_json::from_str("null")
        } else {
            serde_json::from_slice(&bytes)
        }
    }

    /// Answers with `reply` as JSON. A reply that cannot be delivered (the asker gave up) is
    /// logged, not an error of the operator.
    pub fn reply<T: Serialize>(self, reply: &T) {
        let body = serde_json::to_vec(reply).unwrap_or_else(|e| {
            serde_json::to_vec(&Refusal {
                ok: false,
                message: format!("the reply could not be encoded: {e}"),
            })
            .unwrap_or_default()
        });
        if let Err(e) = self.query.reply(self.key.clone(), body).wait() {
            tracing::warn!("cannot answer {}: {e}", self.query.key_expr());
        }
    }

    /// Answers `{"ok": false, "message": …}`.
    pub fn refuse(self, message: impl Into<String>) {
        let refusal = Refusal {
            ok: false,
            message: message.into(),
        };
        self.reply(&refusal);
    }
}
