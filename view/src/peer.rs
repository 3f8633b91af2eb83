//! One client's connection: the handshake, then its mailbox written to the socket as fast as
//! the client reads, and its subscriptions read from it. Nothing a client sends can stop the
//! view: a message it should not send is answered with an error status.

use std::{net::SocketAddr, sync::Arc};

use foxglove::websocket::ws_protocol::{client::ClientMessage, server::Status};
use futures_util::{SinkExt, StreamExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;

use crate::hub::{Client, Hub};

/// Serves one client until it goes, or the view stops (the task is dropped).
pub(crate) async fn serve(stream: TcpStream, addr: SocketAddr, hub: Arc<Hub>, info: Message) {
    let (websocket, subprotocol) = match crate::handshake::accept(stream).await {
        Ok(accepted) => accepted,
        Err(error) => {
            tracing::info!("client {addr} refused: {error}");
            return;
        }
    };
    tracing::info!("client {addr} connected ({subprotocol})");
    let client = hub.join(info);
    let (mut sink, mut stream) = websocket.split();
    let writer = async {
        loop {
            if client.mail().overflowed() {
                let status = Status::error(
                    "hitl-flow view: disconnected: this client has not read its control messages",
                );
                let _ = sink.send(Message::from(&status)).await;
                return "it stopped reading";
            }
            let next = client.mail().take();
            match next {
                Some(message) => {
                    if sink.send(message).await.is_err() {
                        return "the connection broke";
                    }
                }
                None => client.wake.notified().await,
            }
        }
    };
    let reader = async {
        while let Some(Ok(message)) = stream.next().await {
            if let Message::Close(_) = message {
                break;
            }
            handle(&hub, &client, &message);
        }
        "it closed the connection"
    };
    let why = tokio::select! {
        why = writer => why,
        why = reader => why,
    };
    hub.leave(&client);
    tracing::info!("client {addr} gone: {why}");
}

fn handle(hub: &Hub, client: &Arc<Client>, message: &Message) {
    let refuse = |text: String| {
        client.mail().control(Message::from(&Status::error(text)));
        client.wake.notify_one();
    };
    match ClientMessage::try_from(message) {
        Ok(ClientMessage::Subscribe(subscribe)) => {
            for subscription in subscribe.subscriptions {
                let outcome = match hub.has_channel(subscription.channel_id) {
                    true => client
                        .mail()
                        .subscribe(subscription.id, subscription.channel_id),
                    false => Err(format!("no channel {}", subscription.channel_id)),
                };
                if let Err(reason) = outcome {
                    refuse(format!("hitl-flow view: subscribe refused: {reason}"));
                }
            }
        }
        Ok(ClientMessage::Unsubscribe(unsubscribe)) => {
            for id in unsubscribe.subscription_ids {
                client.mail().unsubscribe(id);
            }
        }
        Ok(ClientMessage::Advertise(_) | ClientMessage::MessageData(_)) => {
            refuse("hitl-flow view is read-only: clients may not publish into the flow".into())
        }
        Ok(ClientMessage::ServiceCallRequest(call)) => match &hub.estop {
            Some(estop) if call.service_id == crate::estop::SERVICE_ID => {
                let (estop, client, call_id) = (estop.clone(), Arc::clone(client), call.call_id);
                tokio::spawn(async move {
                    let answer = estop.call(call_id).await;
                    client.mail().control(answer);
                    client.wake.notify_one();
                });
            }
            _ => {
                let failure = crate::estop::failure(
                    call.service_id,
                    call.call_id,
                    "hitl-flow view offers no such service (the e-stop only with --allow-estop)",
                );
                client.mail().control(failure);
                client.wake.notify_one();
            }
        },
        Ok(other) => tracing::debug!("ignored client message {other:?}"),
        Err(error) => tracing::debug!("unreadable client message: {error}"),
    }
}
