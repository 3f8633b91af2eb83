//! The WebSocket handshake: which Foxglove subprotocol a client gets.
//!
//! `foxglove.sdk.v1` is what current Foxglove asks for, `foxglove.websocket.v1` what Lichtblick
//! and the `@foxglove/ws-protocol` client ask for: the same messages (inline schemas in
//! `advertise`) under two names. `foxglove.sdk.v1.1` (schema tables) is not offered.

use tokio::net::TcpStream;
use tokio_tungstenite::{
    tungstenite::{
        self,
        handshake::server::{ErrorResponse, Request, Response},
        http::{HeaderValue, StatusCode},
    },
    WebSocketStream,
};

/// The subprotocols the view speaks, preferred first.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];

/// The subprotocol to answer a client offering `offered`: the first of [`SUBPROTOCOLS`] it
/// offers, whatever its order.
pub(crate) fn select<'a>(offered: impl IntoIterator<Item = &'a str>) -> Option<&'static str> {
    let offered: Vec<&str> = offered.into_iter().map(str::trim).collect();
    SUBPROTOCOLS.into_iter().find(|ours| offered.contains(ours))
}

/// Completes the handshake, refusing (400) a client that offers none of [`SUBPROTOCOLS`].
pub(crate) async fn accept(
    stream: TcpStream,
) -> Result<(WebSocketStream<TcpStream>, &'static str), tungstenite::Error> {
    let mut chosen = None;
    let callback = |request: &Request, mut response: Response| {
        let offered = request
            .headers()
            .get_all("sec-websocket-protocol")
            .iter()
            .flat_map(|value| value.to_str().unwrap_or_default().split(','));
        let Some(subprotocol) = select(offered) else {
            let mut refusal = ErrorResponse::new(Some(format!(
                "hitl-flow view speaks the Foxglove WebSocket protocol: offer one of {} as the subprotocol",
                SUBPROTOCOLS.join(", ")
            )));
            *refusal.status_mut() = StatusCode::BAD_REQUEST;
            return Err(refusal);
        };
        response.headers_mut().insert(
            "sec-websocket-protocol",
            HeaderValue::from_static(subprotocol),
        );
        chosen = Some(subprotocol);
        Ok(response)
    };
    let websocket = tokio_tungstenite::accept_hdr_async(stream, callback).await?;
    let subprotocol = chosen.unwrap_or(SUBPROTOCOLS[0]);
    Ok((websocket, subprotocol))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_names_of_the_protocol_are_accepted() {
        assert_eq!(
            select(["foxglove.websocket.v1"]),
            Some("foxglove.websocket.v1")
        );
        assert_eq!(select(["foxglove.sdk.v1"]), Some("foxglove.sdk.v1"));
        assert_eq!(
            select(["foxglove.websocket.v1", " foxglove.sdk.v1"]),
            Some("foxglove.sdk.v1")
        );
        assert_eq!(select(["foxglove.sdk.v1.1"]), None);
        assert_eq!(select(["chat", ""]), None);
    }
}
