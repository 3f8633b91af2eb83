//! The SDK's event loop over real Zenoh sessions on loopback: inputs, timers, control requests
//! with typed replies, liveliness, the operator's own channel, and shutdown ending a wait.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    collections::BTreeMap,
    net::TcpListener,
    time::{Duration, Instant},
};

use hitl_schemas::{encode, HumanInput, Tick};
use hitl_sdk::{
    keys,
    wiring::{InputWiring, OutputWiring, Wiring},
    InputMode, Node,
};
use serde_json::json;
use zenoh::{Session, Wait};

const FLOW: &str = "events-test";
const WAIT: Duration = Duration::from_secs(10);

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A node listening on `port` with inputs `human` (HumanInput) and `tick` (Tick, every).
fn node(port: u16) -> Node {
    let input = |name: &str, r#type: &str, mode| InputWiring {
        key: keys::data(FLOW, "peer", name),
        r#type: Some(r#type.into()),
        mode,
        queue: 64,
    };
    let wiring = Wiring {
        flow: FLOW.into(),
        operator: "op".into(),
        inputs: BTreeMap::from([
            (
                "human".into(),
                input("human", "HumanInput", InputMode::Latest),
            ),
            ("tick".into(), input("tick", "Tick", InputMode::Every)),
        ]),
        outputs: BTreeMap::<String, OutputWiring>::new(),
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

/// Publishes `bytes` on `key` once a subscriber matches.
fn put_when_matched(session: &Session, key: String, bytes: Vec<u8>) {
    let publisher = session.declare_publisher(key).wait().unwrap();
    let deadline = Instant::now() + WAIT;
    while !publisher.matching_status().wait().unwrap().matching() {
        assert!(Instant::now() < deadline, "no subscriber matched");
        std::thread::yield_now();
    }
    publisher.put(bytes).wait().unwrap();
}

#[derive(Debug)]
enum Ev {
    Human(HumanInput),
    Tick(Tick),
    Timer,
    Estop(hitl_sdk::Request),
    Alive(bool),
    Own(u32),
}

#[test]
fn inputs_timers_controls_liveliness_and_channels_arrive_as_events() {
    let port = free_port();
    let node = node(port);
    let mut events = node.events::<Ev>();
    events.input("human", Ev::Human).unwrap();
    events.input("tick", Ev::Tick).unwrap();
    events.control("estop", Ev::Estop).unwrap();
    events.liveliness("peer", Ev::Alive).unwrap();
    let own = events.channel();
    let peer = peer(port);

    // Liveliness: the peer's token appears.
    let token = peer
        .liveliness()
        .declare_token(keys::alive(FLOW, "peer"))
        .wait()
        .unwrap();
    let event = events.next_timeout(WAIT).unwrap();
    assert!(matches!(event.value, Ev::Alive(true)), "{event:?}");

    // An input, decoded and stamped on arrival.
    let before = hitl_sdk::now_ns();
    let human = HumanInput {
        deadman: true,
        axes: vec![0.5, 0.0, 0.0, 0.0],
        ..HumanInput::default()
    };
    put_when_matched(
        &peer,
        keys::data(FLOW, "peer", "human"),
        encode(&human).unwrap(),
    );
    let event = events.next_timeout(WAIT).unwrap();
    match event.value {
        Ev::Human(h) => assert!(h.deadman && h.axes[0] == 0.5),
        other => panic!("expected the human input, got {other:?}"),
    }
    assert!(event.received_ns >= before);

    // Garbage on an input is counted, never returned; the next good message still arrives.
    put_when_matched(&peer, keys::data(FLOW, "peer", "tick"), vec![0xff, 0x00]);
    put_when_matched(
        &peer,
        keys::data(FLOW, "peer", "tick"),
        encode(&Tick {
            count: 7,
            ..Tick::default()
        })
        .unwrap(),
    );
    let event = events.next_timeout(WAIT).unwrap();
    assert!(
        matches!(event.value, Ev::Tick(Tick { count: 7, .. })),
        "{event:?}"
    );
    assert_eq!(events.decode_errors(), 1);

    // A control request with a typed reply.
    let asker = spawn("asker", {
        let peer = peer.clone();
        move || {
            let replies = peer
                .get(keys::control(FLOW, "op", "estop"))
                .payload(r#"{"reset":true}"#)
                .timeout(WAIT)
                .wait()
                .unwrap();
            let reply = replies.recv().unwrap();
            let bytes = reply.result().unwrap().payload().to_bytes().into_owned();
            serde_json::from_slice::<serde_json::Value>(&bytes).unwrap()
        }
    });
    let event = events.next_timeout(WAIT).unwrap();
    let Ev::Estop(request) = event.value else {
        panic!("expected the estop request, got {:?}", event.value);
    };
    #[derive(serde::Deserialize)]
    struct Ask {
        reset: bool,
    }
    assert!(request.json::<Ask>().unwrap().reset);
    request.reply(&json!({ "ok": true, "state": "landed" }));
    assert_eq!(asker.join().unwrap()["state"], "landed");

    // The operator's own thread.
    spawn("own", move || own.send(Ev::Own(42)));
    let event = events.next_timeout(WAIT).unwrap();
    assert!(matches!(event.value, Ev::Own(42)), "{event:?}");

    // The token goes: a liveliness event says so.
    token.undeclare().wait().unwrap();
    let event = events.next_timeout(WAIT).unwrap();
    assert!(matches!(event.value, Ev::Alive(false)), "{event:?}");
}

#[test]
fn a_timer_fires_on_its_period_and_shutdown_ends_a_wait_at_once() {
    let node = node(free_port());
    let mut events = node.events::<Ev>();
    events
        .timer(Duration::from_millis(20), || Ev::Timer)
        .unwrap();
    let start = Instant::now();
    for _ in 0..5 {
        assert!(matches!(
            events.next_timeout(WAIT).unwrap().value,
            Ev::Timer
        ));
    }
    let elapsed = start.elapsed();
    assert!(elapsed >= Duration::from_millis(100), "{elapsed:?}");

    // A loop with nothing to wait for but shutdown: another thread stops the node.
    let mut idle = node.events::<Ev>();
    let flag = node.running_flag();
    let stopper = spawn("stopper", move || {
        std::thread::sleep(Duration::from_millis(50));
        let at = Instant::now();
        flag.stop();
        at
    });
    assert!(idle.next().is_none(), "shutdown ends the wait with None");
    let woke = Instant::now();
    let stopped_at = stopper.join().unwrap();
    assert!(
        woke.duration_since(stopped_at) < Duration::from_millis(20),
        "woke {:?} after the stop",
        woke.duration_since(stopped_at)
    );
    assert!(!idle.is_running());
}

#[test]
fn a_full_channel_holds_its_sender_until_the_loop_takes_one() {
    use hitl_sdk::CHANNEL_CAPACITY;
    let node = node(free_port());
    let mut events = node.events::<Ev>();
    let own = events.channel();
    let (progress, sent) = std::sync::mpsc::sync_channel(CHANNEL_CAPACITY + 2);
    let sender = spawn("flooder", move || {
        for i in 0..=CHANNEL_CAPACITY {
            own.send(Ev::Own(i as u32));
            progress.send(i).unwrap();
        }
    });
    // The first CHANNEL_CAPACITY go straight in…
    for i in 0..CHANNEL_CAPACITY {
        assert_eq!(sent.recv_timeout(WAIT).unwrap(), i);
    }
    // …the next waits for room (never unbounded memory)…
    assert!(sent.recv_timeout(Duration::from_millis(200)).is_err());
    // …which taking one event makes.
    assert!(matches!(
        events.next_timeout(WAIT).unwrap().value,
        Ev::Own(0)
    ));
    assert_eq!(sent.recv_timeout(WAIT).unwrap(), CHANNEL_CAPACITY);
    sender.join().unwrap();
    // A loop that is gone releases a waiting sender instead of holding it for ever.
    let own = events.channel();
    for _ in 0..CHANNEL_CAPACITY {
        own.send(Ev::Own(1));
    }
    let blocked = spawn("blocked", move || own.send(Ev::Own(2)));
    drop(events);
    blocked.join().unwrap();
}

#[test]
fn a_flood_of_control_requests_is_bounded_and_the_loop_still_answers() {
    use hitl_sdk::CONTROL_QUEUE;
    let port = free_port();
    let node = node(port);
    let mut events = node.events::<Ev>();
    events.control("estop", Ev::Estop).unwrap();
    // Declared before the peer connects, so the peer knows it from the start.
    let mut marker = node.events::<Ev>();
    marker.control("marker", Ev::Estop).unwrap();
    let peer = peer(port);
    let key = keys::control(FLOW, "op", "estop");
    // Wait until the queryable is reachable: the first request is answered.
    let first = spawn("first", {
        let (peer, key) = (peer.clone(), key.clone());
        move || peer.get(key).timeout(WAIT).wait().unwrap().recv().is_ok()
    });
    let Ev::Estop(request) = events.next_timeout(WAIT).unwrap().value else {
        panic!("expected a request");
    };
    request.reply(&json!({ "ok": true }));
    assert!(first.join().unwrap());
    // Then a flood while the loop looks away: only CONTROL_QUEUE wait for it. A marker request
    // on another loop, sent after the flood over the same link, says when all of it is in.
    let ask_marker = || {
        spawn("marker", {
            let peer = peer.clone();
            move || {
                let key = keys::control(FLOW, "op", "marker");
                peer.get(key).timeout(WAIT).wait().unwrap().recv().is_ok()
            }
        })
    };
    // Once one marker request is answered, the peer knows the marker's queryable.
    let known = ask_marker();
    let Ev::Estop(request) = marker.next_timeout(WAIT).unwrap().value else {
        panic!("expected the marker");
    };
    request.reply(&json!({ "ok": true }));
    assert!(known.join().unwrap());
    let flood = CONTROL_QUEUE * 4;
    let receivers: Vec<_> = (0..flood)
        .map(|_| {
            peer.get(key.clone())
                .timeout(Duration::from_secs(5))
                .wait()
                .unwrap()
        })
        .collect();
    let _last = ask_marker();
    assert!(marker.next_timeout(WAIT).is_some(), "the marker arrives");
    let mut answered = 0;
    while let Some(event) = events.try_next() {
        let Ev::Estop(request) = event.value else {
            panic!("expected a request");
        };
        request.reply(&json!({ "ok": true }));
        answered += 1;
    }
    assert_eq!(answered, CONTROL_QUEUE);
    // The queued ones got their reply; the rest ended without one, at once.
    let replied = receivers
        .into_iter()
        .filter(|replies| replies.recv().is_ok_and(|reply| reply.result().is_ok()))
        .count();
    assert_eq!(replied, CONTROL_QUEUE);
}

fn spawn<T: Send + 'static>(
    name: &str,
    f: impl FnOnce() -> T + Send + 'static,
) -> std::thread::JoinHandle<T> {
    std::thread::Builder::new()
        .name(name.into())
        .spawn(f)
        .unwrap()
}
