//! The one service the view may offer, only when asked to (`--allow-estop`): `/hitl/estop`,
//! the flow's e-stop verb sent to every operator that answers it — what `hitl-flow estop FLOW`
//! does, with the view's own Zenoh identity, so a secured flow's access rules judge it as any
//! station's e-stop (any station may stop; none may reset from here).

use std::{borrow::Cow, time::Duration};

use foxglove::websocket::ws_protocol::{
    schema::Schema,
    server::{
        advertise_services::Service, AdvertiseServices, ServiceCallFailure, ServiceCallResponse,
    },
};
use hitl_sdk::keys;
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::Message;
use zenoh::query::{ConsolidationMode, QueryTarget};

pub(crate) const SERVICE_ID: u32 = 1;
pub(crate) const SERVICE_NAME: &str = "/hitl/estop";
/// How long a call waits for the operators' answers.
const ANSWERS_WITHIN: Duration = Duration::from_secs(2);

const REQUEST_SCHEMA: &str = r#"{"title":"hitl.EstopRequest","description":"Stops the vehicle: it lands in place and stays in EStop until `hitl-flow estop FLOW --reset`. Nothing to fill in.","type":"object"}"#;
const RESPONSE_SCHEMA: &str = r#"{"title":"hitl.EstopResponse","type":"object","properties":{"ok":{"type":"boolean","description":"at least one operator obeyed"},"answers":{"type":"array","items":{"type":"object","properties":{"operator":{"type":"string"},"answer":{}}}}}}"#;

/// Who to stop, and through which session.
#[derive(Clone)]
pub(crate) struct Estop {
    pub(crate) session: zenoh::Session,
    pub(crate) flow: String,
}

impl std::fmt::Debug for Estop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Estop").field("flow", &self.flow).finish()
    }
}

/// The service's advertisement.
pub(crate) fn advertise() -> Option<Message> {
    let service = Service::new(SERVICE_ID, SERVICE_NAME, "hitl.Estop")
        .with_request(
            "json",
            Schema::new("hitl.EstopRequest", "jsonschema", REQUEST_SCHEMA.as_bytes()),
        )
        .ok()?
        .with_response(
            "json",
            Schema::new(
                "hitl.EstopResponse",
                "jsonschema",
                RESPONSE_SCHEMA.as_bytes(),
            ),
        )
        .ok()?;
    Some(Message::from(&AdvertiseServices::new([service])))
}

/// A service call that cannot be served, answered as such.
pub(crate) fn failure(service_id: u32, call_id: u32, message: impl Into<String>) -> Message {
    Message::from(&ServiceCallFailure::new(service_id, call_id, message))
}

impl Estop {
    /// Sends the e-stop and answers call `call_id` with every operator's answer.
    pub(crate) async fn call(&self, call_id: u32) -> Message {
        match self.stop().await {
            Ok(answer) => Message::from(&ServiceCallResponse {
                service_id: SERVICE_ID,
                call_id,
                encoding: Cow::Borrowed("json"),
                payload: Cow::Owned(answer),
            }),
            Err(reason) => failure(SERVICE_ID, call_id, reason),
        }
    }

    async fn stop(&self) -> Result<Vec<u8>, String> {
        let flow = &self.flow;
        tracing::warn!("e-stop of flow '{flow}' requested by a view client");
        let replies = self
            .session
            .get(keys::control(flow, "*", keys::ESTOP))
            .target(QueryTarget::All)
            .consolidation(ConsolidationMode::None)
            .timeout(ANSWERS_WITHIN)
            .await
            .map_err(|e| format!("cannot send the e-stop to flow '{flow}': {e}"))?;
        let mut answers = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            answers.push(match reply.result() {
                Ok(sample) => {
                    let operator = keys::parse_control(sample.key_expr().as_str())
                        .map_or("?", |(_, operator, _)| operator)
                        .to_owned();
                    let bytes = sample.payload().to_bytes();
                    let answer = serde_json::from_slice::<Value>(&bytes)
                        .unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&bytes).into()));
                    json!({ "operator": operator, "answer": answer })
                }
                Err(error) => json!({
                    "operator": "?",
                    "answer": { "ok": false, "message": String::from_utf8_lossy(&error.payload().to_bytes()) },
                }),
            });
        }
        if answers.is_empty() {
            return Err(format!(
                "no operator of flow '{flow}' answered the e-stop within {} s",
                ANSWERS_WITHIN.as_secs()
            ));
        }
        let obeyed = answers
            .iter()
            .any(|a| a["answer"]["ok"].as_bool() == Some(true));
        serde_json::to_vec(&json!({ "ok": obeyed, "answers": answers })).map_err(|e| e.to_string())
    }
}
