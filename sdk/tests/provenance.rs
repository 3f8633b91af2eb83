//! Provenance through real Zenoh sessions on loopback: an output's `send_from` carries the
//! chain of the message it was computed from and adds the operator's hop; a plain `send`
//! starts a chain at the message's stamp; a peer's absurd chain is refused, a full one bounded.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    collections::BTreeMap,
    net::TcpListener,
    sync::mpsc,
    time::{Duration, Instant},
};

use hitl_schemas::{decode, encode, Chain, Features, Header, Hop, Image};
use hitl_sdk::{
    keys,
    wiring::{InputWiring, OutputWiring, Wiring},
    Cause, InputMode, Node,
};
use serde_json::json;
use zenoh::{Session, Wait};

const FLOW: &str = "provenance-test";
const WAIT: Duration = Duration::from_secs(10);

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The operator `detector`: `image` in (every), `features` out.
fn detector(port: u16) -> Node {
    let wiring = Wiring {
        flow: FLOW.into(),
        operator: "detector".into(),
        inputs: BTreeMap::from([(
            "image".into(),
            InputWiring {
                key: keys::data(FLOW, "camera", "image"),
                r#type: Some("Image".into()),
                mode: InputMode::Every,
                queue: 8,
            },
        )]),
        outputs: BTreeMap::from([(
            "features".into(),
            OutputWiring {
                key: keys::data(FLOW, "detector", "features"),
                r#type: Some("Features".into()),
            },
        )]),
        params: json!({}),
        zenoh: json!({
            "mode": "peer",
            "listen": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
            "scouting": { "multicast": { "enabled": false } },
        }),
    };
    Node::from_wiring(wiring).unwrap()
}

fn peer(port: u16) -> Session {
    let config = json!({
        "mode": "peer",
        "connect": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
        "scouting": { "multicast": { "enabled": false } },
    });
    zenoh::open(zenoh::Config::from_json5(&config.to_string()).unwrap())
        .wait()
        .unwrap()
}

/// Puts `messages` until an image whose chain has `hops` hops arrives (a first message on a
/// fresh route can be lost while Zenoh's routes settle; a test must not hang on it); that event.
fn deliver(
    publisher: &zenoh::pubsub::Publisher<'_>,
    messages: &[Vec<u8>],
    images: &mut hitl_sdk::Events<Image>,
    hops: usize,
) -> hitl_sdk::Event<Image> {
    let deadline = Instant::now() + WAIT;
    loop {
        assert!(
            Instant::now() < deadline,
            "no image with {hops} hops arrived"
        );
        for message in messages {
            publisher.put(message.clone()).wait().unwrap();
        }
        while let Some(event) = images.next_timeout(Duration::from_millis(200)) {
            if event.value.chain.hops.len() == hops {
                return event;
            }
        }
    }
}

fn image_with(chain: Chain) -> Image {
    Image {
        header: Header {
            seq: 4,
            stamp_ns: 1_000,
            ..Default::default()
        },
        width: 1,
        height: 1,
        data: vec![0].into(),
        chain,
        ..Image::default()
    }
}

#[test]
fn send_from_carries_the_chain_on_and_adds_the_operators_hop() {
    let port = free_port();
    let node = detector(port);
    let mut images = node.events::<Image>();
    images.input("image", |m: Image| m).unwrap();
    let mut features_out = node.output::<Features>("features").unwrap();
    let peer = peer(port);
    let (tx, features) = mpsc::sync_channel::<Features>(16);
    let _subscriber = peer
        .declare_subscriber(keys::data(FLOW, "detector", "features"))
        .callback(move |s| {
            let _ = tx.send(decode(&s.payload().to_bytes()).unwrap());
        })
        .wait()
        .unwrap();
    let publisher = peer
        .declare_publisher(keys::data(FLOW, "camera", "image"))
        .wait()
        .unwrap();
    let deadline = Instant::now() + WAIT;
    while !publisher.matching_status().wait().unwrap().matching() {
        assert!(Instant::now() < deadline, "the detector never subscribed");
        std::thread::yield_now();
    }
    assert!(matches!(
        features_out.wait_for_consumer(WAIT).unwrap(),
        hitl_sdk::Barrier::Consumer
    ));

    // An image with its camera's hop, as the SDK on the camera's side sends it.
    let camera_hop = Hop {
        operator: "camera".into(),
        seq: 4,
        received_ns: 0,
        sent_ns: 1_500,
    };
    let sent = Chain::starting(1_000).extended(camera_hop.clone());
    let event = deliver(
        &publisher,
        &[encode(&image_with(sent)).unwrap()],
        &mut images,
        1,
    );
    let before_send = hitl_sdk::now_ns();
    let result = features_out
        .send_from(
            Cause::of(&event.value, event.received_ns),
            Features::default(),
        )
        .unwrap();
    let got = features.recv_timeout(WAIT).unwrap();
    assert_eq!(
        got.chain, result.chain,
        "what arrived is what send_from says"
    );
    assert_eq!(got.chain.origin_ns, 1_000);
    let [camera, detector] = got.chain.hops.as_slice() else {
        panic!("two hops: {:?}", got.chain);
    };
    assert_eq!(camera, &camera_hop);
    assert_eq!(detector.operator, "detector");
    assert_eq!((detector.seq, got.header.seq), (result.seq, result.seq));
    assert_eq!(detector.received_ns, event.received_ns);
    assert!(detector.sent_ns >= before_send);

    // A plain send starts a chain at the message's stamp.
    features_out
        .send(Features {
            header: Header {
                seq: 0,
                stamp_ns: 77,
                ..Default::default()
            },
            ..Features::default()
        })
        .unwrap();
    let origin = features.recv_timeout(WAIT).unwrap();
    assert_eq!(origin.chain.origin_ns, 77);
    assert_eq!(origin.chain.hops.len(), 1);
    assert_eq!(
        origin.chain.hops[0].received_ns, 0,
        "an origin received nothing"
    );

    // A peer's chain of a thousand hops is refused on decoding (no SDK sends one) and counted;
    // a full one (16 hops) comes out bounded, its origin's hop kept.
    let chain_of = |len: u64| {
        let mut chain = Chain::starting(u64::MAX);
        chain.hops = (0..len)
            .map(|i| Hop {
                operator: format!("x{i}"),
                seq: i,
                received_ns: u64::MAX,
                sent_ns: 0,
            })
            .collect();
        chain
    };
    let pair =
        [1000, Chain::MAX_HOPS as u64].map(|len| encode(&image_with(chain_of(len))).unwrap());
    // Only the full one arrives: the thousand-hop one is refused on decoding.
    let event = deliver(&publisher, &pair, &mut images, Chain::MAX_HOPS);
    features_out
        .send_from(
            Cause::of(&event.value, event.received_ns),
            Features::default(),
        )
        .unwrap();
    let bounded = features.recv_timeout(WAIT).unwrap().chain;
    assert_eq!(bounded.hops.len(), Chain::MAX_HOPS);
    assert_eq!(bounded.hops[0].operator, "x0");
    assert_eq!(
        bounded.hops[1].operator, "x2",
        "the oldest after the origin's went"
    );
    assert_eq!(
        bounded.hops.last().map(|h| h.operator.as_str()),
        Some("detector")
    );
}
