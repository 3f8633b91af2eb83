//! What an operator declares, for tools: every node answers `hitl/<flow>/@ports/<operator>`
//! with its inputs and outputs — the key and message type of each — as JSON, so `hitl-flow
//! topic list` shows who publishes and who subscribes what in a running flow without reading
//! its file (it may be on another machine, or changed by `--set`).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use zenoh::{query::Query, Wait};

use crate::wiring::Wiring;

/// One operator's declared ports. Unknown fields are ignored: a newer SDK may say more.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Ports {
    /// Input name → the key it subscribes to and the type it expects.
    #[serde(default)]
    pub inputs: BTreeMap<String, PortKey>,
    /// Output name → the key it publishes on and its type.
    #[serde(default)]
    pub outputs: BTreeMap<String, PortKey>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PortKey {
    pub key: String,
    #[serde(default)]
    pub r#type: Option<String>,
}

impl Ports {
    pub fn of(wiring: &Wiring) -> Self {
        Ports {
            inputs: wiring
                .inputs
                .iter()
                .map(|(name, input)| {
                    let port = PortKey {
                        key: input.key.clone(),
                        r#type: input.r#type.clone(),
                    };
                    (name.clone(), port)
                })
                .collect(),
            outputs: wiring
                .outputs
                .iter()
                .map(|(name, output)| {
                    let port = PortKey {
                        key: output.key.clone(),
                        r#type: output.r#type.clone(),
                    };
                    (name.clone(), port)
                })
                .collect(),
        }
    }
}

/// Answers a question on this node's ports `key` with `answer` (its [`Ports`] as JSON, made
/// once) — on its own key, not the question's: `@ports/*` asks every operator at once, and the
/// asker tells them apart by the key each answers on.
pub(crate) fn answer(query: &Query, key: &str, answer: &[u8]) {
    let _ = query.reply(key, answer.to_vec()).wait();
}
