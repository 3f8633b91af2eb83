//! The view's protocol with a plain WebSocket client and an in-process Zenoh session (no flow,
//! no router): the handshake's subprotocols, an output becoming a channel on its first message,
//! a subscription delivering the recorder's JSON, and the refusals of a read-only view.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use hitl_schemas::{Header, Tick};
use serde_json::{json, Value};
use tokio::net::TcpStream;
use tokio_tungstenite::{
    tungstenite::{client::IntoClientRequest, Message},
    MaybeTlsStream, WebSocketStream,
};
use zenoh::{bytes::Encoding, Wait};

type Socket = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// A session that talks to nobody but itself.
fn lonely_session() -> zenoh::Session {
    let config = zenoh::Config::from_json5(
        r#"{ mode: "peer", scouting: { multicast: { enabled: false }, gossip: { enabled: false } },
             listen: { endpoints: [] }, connect: { endpoints: [] } }"#,
    )
    .unwrap();
    zenoh::open(config).wait().unwrap()
}

fn start(session: &zenoh::Session) -> hitl_view::View {
    let options = hitl_view::Options {
        flow: "t".into(),
        listen: "127.0.0.1:0".parse().unwrap(),
        throttles: Vec::new(),
        allow_estop: false,
    };
    hitl_view::View::start(session, options).unwrap()
}

async fn connect(
    view: &hitl_view::View,
    subprotocol: Option<&str>,
) -> Result<(Socket, Option<String>), String> {
    let mut request = format!("ws://{}", view.local_addr())
        .into_client_request()
        .unwrap();
    if let Some(subprotocol) = subprotocol {
        request
            .headers_mut()
            .insert("sec-websocket-protocol", subprotocol.parse().unwrap());
    }
    match tokio_tungstenite::connect_async(request).await {
        Ok((socket, response)) => {
            let chosen = response
                .headers()
                .get("sec-websocket-protocol")
                .map(|v| v.to_str().unwrap().to_owned());
            Ok((socket, chosen))
        }
        Err(error) => Err(error.to_string()),
    }
}

/// The next message, within 10 s.
async fn next(socket: &mut Socket) -> Message {
    tokio::time::timeout(Duration::from_secs(10), socket.next())
        .await
        .expect("a message within 10 s")
        .expect("the socket is open")
        .expect("a readable message")
}

/// The next JSON message whose `op` is `op`.
async fn next_op(socket: &mut Socket, op: &str) -> Value {
    loop {
        if let Message::Text(text) = next(socket).await {
            let json: Value = serde_json::from_str(&text).unwrap();
            if json["op"] == op {
                return json;
            }
        }
    }
}

fn put_tick(session: &zenoh::Session, count: u64) -> Tick {
    let tick = Tick {
        header: Header {
            seq: count,
            stamp_ns: 1_000 + count,
            ..Header::default()
        },
        count,
        ..Tick::default()
    };
    session
        .put("hitl/t/op/tick", hitl_schemas::encode(&tick).unwrap())
        .encoding(Encoding::APPLICATION_CBOR.with_schema("Tick"))
        .wait()
        .unwrap();
    tick
}

// Zenoh blocks only inside a multi-thread runtime.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_offering_neither_name_of_the_protocol_is_refused() {
    let session = lonely_session();
    let view = start(&session);
    let refused = connect(&view, None).await.expect_err("refused");
    assert!(refused.contains("400"), "{refused}");
    let refused = connect(&view, Some("foxglove.sdk.v1.1"))
        .await
        .expect_err("refused");
    assert!(refused.contains("400"), "{refused}");
    for name in hitl_view::SUBPROTOCOLS {
        let (_, chosen) = connect(&view, Some(name)).await.unwrap();
        assert_eq!(chosen.as_deref(), Some(name));
    }
}

// Zenoh blocks only inside a multi-thread runtime.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_output_becomes_a_channel_and_a_subscription_gets_the_recorded_json() {
    let session = lonely_session();
    let view = start(&session);
    let (mut socket, _) = connect(&view, Some("foxglove.websocket.v1")).await.unwrap();
    let info = next_op(&mut socket, "serverInfo").await;
    assert_eq!(info["capabilities"], json!([]), "{info}");

    put_tick(&session, 1);
    let advertise = next_op(&mut socket, "advertise").await;
    let channel = &advertise["channels"][0];
    assert_eq!(channel["topic"], "/op/tick", "{advertise}");
    assert_eq!(channel["schemaName"], "hitl.Tick", "{advertise}");
    assert_eq!(channel["encoding"], "json", "{advertise}");
    let schema: Value = serde_json::from_str(channel["schema"].as_str().unwrap()).unwrap();
    assert_eq!(
        schema["title"], "Tick",
        "the registry's JSON Schema: {schema}"
    );

    let subscribe =
        json!({ "op": "subscribe", "subscriptions": [{ "id": 5, "channelId": channel["id"] }] });
    socket
        .send(Message::Text(subscribe.to_string().into()))
        .await
        .unwrap();
    // The view reads a client's messages in order: once the refusal of this advertisement is
    // back, the subscription is in place.
    let publish = json!({ "op": "advertise", "channels": [{ "id": 1, "topic": "/x", "encoding": "json", "schemaName": "x" }] });
    socket
        .send(Message::Text(publish.to_string().into()))
        .await
        .unwrap();
    let refusal = next_op(&mut socket, "status").await;
    assert_eq!(refusal["level"], 2, "{refusal}");
    assert!(
        refusal["message"].as_str().unwrap().contains("read-only"),
        "{refusal}"
    );

    let tick = put_tick(&session, 2);
    let frame = loop {
        if let Message::Binary(frame) = next(&mut socket).await {
            break frame;
        }
    };
    assert_eq!(frame[0], 1, "MessageData");
    assert_eq!(u32::from_le_bytes(frame[1..5].try_into().unwrap()), 5);
    let message: Value = serde_json::from_slice(&frame[13..]).unwrap();
    assert_eq!(message, serde_json::to_value(&tick).unwrap());

    // No services without --allow-estop.
    let mut call = vec![2u8];
    for field in [1u32, 9, 4] {
        call.extend_from_slice(&field.to_le_bytes());
    }
    call.extend_from_slice(b"json{}");
    socket.send(Message::Binary(call.into())).await.unwrap();
    let failure = next_op(&mut socket, "serviceCallFailure").await;
    assert_eq!(failure["callId"], 9, "{failure}");
    drop(view);
}
