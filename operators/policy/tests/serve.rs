//! The policy operator in this process over real Zenoh on loopback and the real ONNX Runtime:
//! every feature vector gets one action carrying its provenance chain on; `policy/load` is answered only once
//! the new model has taken over (the next action and `policy/info` show it); a bad model is
//! refused with its reason and the running one stays. Models from make_models.py.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    collections::BTreeMap,
    net::TcpListener,
    path::{Path, PathBuf},
    sync::mpsc,
    time::{Duration, Instant},
};

use hitl_op_policy::Policy;
use hitl_schemas::{encode, Features, Header, ModelFile, PolicyAction};
use hitl_sdk::{
    keys,
    wiring::{InputWiring, OutputWiring, Wiring},
    InputMode, Node, Operator,
};
use serde_json::{json, Value};
use zenoh::{Session, Wait};

const WAIT: Duration = Duration::from_secs(20);

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn models() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hitl-policy-serve-{}", std::process::id()));
    let status = std::process::Command::new(root().join(".venv/bin/python"))
        .arg(root().join("tests/fixtures/models/make_models.py"))
        .arg(&dir)
        .status()
        .expect("run scripts/setup first: .venv/bin/python is missing");
    assert!(status.success());
    dir
}

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn wiring(flow: &str, port: u16, model: &Path) -> Wiring {
    let output = |name: &str, r#type: &str| {
        (
            name.to_owned(),
            OutputWiring {
                key: keys::data(flow, "policy", name),
                r#type: Some(r#type.into()),
            },
        )
    };
    Wiring {
        flow: flow.into(),
        operator: "policy".into(),
        inputs: BTreeMap::from([(
            "features".into(),
            InputWiring {
                key: keys::data(flow, "detector", "features"),
                r#type: Some("Features".into()),
                mode: InputMode::Every,
                queue: 64,
            },
        )]),
        outputs: BTreeMap::from([
            output("action", "PolicyAction"),
            output("info", "PolicyInfo"),
            output("model", "ModelFile"),
        ]),
        params: json!({ "model": model }),
        zenoh: json!({
            "mode": "peer",
            "listen": { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
            "scouting": { "multicast": { "enabled": false } },
        }),
    }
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

fn ask(session: &Session, flow: &str, verb: &str, payload: Option<Vec<u8>>) -> Value {
    let mut get = session
        .get(keys::control(flow, "policy", verb))
        .timeout(WAIT);
    if let Some(bytes) = payload {
        get = get.payload(bytes);
    }
    let reply = get.wait().unwrap().recv().expect("no answer");
    serde_json::from_slice(&reply.result().unwrap().payload().to_bytes()).unwrap()
}

#[test]
fn actions_carry_the_trace_and_a_load_is_answered_after_the_swap() {
    let models = models();
    let flow = format!("policy-serve-{}", std::process::id());
    let port = free_port();
    let node = Node::from_wiring(wiring(&flow, port, &models.join("a.onnx"))).unwrap();
    let params = node.params::<hitl_op_policy::Params>().unwrap();
    let running = node.running_flag();
    let (ended_tx, ended) = mpsc::sync_channel(1);
    std::thread::Builder::new()
        .name("policy-under-test".into())
        .spawn(move || {
            let _ = ended_tx.send(Policy::run(node, params).map_err(|e| e.to_string()));
        })
        .unwrap();

    let session = peer(port);
    // Bounded: the test reads each action before it sends the next feature vector.
    let (action_tx, actions) = mpsc::sync_channel::<PolicyAction>(16);
    let _actions = session
        .declare_subscriber(keys::data(&flow, "policy", "action"))
        .callback(move |s| {
            let _ = action_tx.send(hitl_schemas::decode(&s.payload().to_bytes()).unwrap());
        })
        .wait()
        .unwrap();
    let (model_tx, model_files) = mpsc::sync_channel::<ModelFile>(4);
    let _models = session
        .declare_subscriber(keys::data(&flow, "policy", "model"))
        .callback(move |s| {
            let _ = model_tx.send(hitl_schemas::decode(&s.payload().to_bytes()).unwrap());
        })
        .wait()
        .unwrap();
    let features = session
        .declare_publisher(keys::data(&flow, "detector", "features"))
        .wait()
        .unwrap();
    let deadline = Instant::now() + WAIT;
    while !features.matching_status().wait().unwrap().matching() {
        assert!(Instant::now() < deadline, "the policy never subscribed");
        std::thread::yield_now();
    }
    let mut seq = 0;
    // Sends one feature vector and returns its action.
    let mut infer = || {
        seq += 1;
        let sent_ns = hitl_sdk::now_ns();
        let f = Features {
            header: Header {
                seq,
                stamp_ns: 0,
                ..Default::default()
            },
            values: vec![0.1; 8],
            valid: true,
            chain: hitl_schemas::Chain::starting(7).extended(hitl_schemas::Hop {
                operator: "detector".into(),
                seq,
                received_ns: 5,
                sent_ns: 6,
            }),
            ..Features::default()
        };
        features.put(encode(&f).unwrap()).wait().unwrap();
        let action = actions.recv_timeout(WAIT).expect("no action");
        assert_eq!(action.input_seq, seq);
        let chain = &action.chain;
        assert_eq!(
            chain.origin_ns, 7,
            "the features' chain is carried on: {chain:?}"
        );
        let [detector, policy] = chain.hops.as_slice() else {
            panic!("the detector's hop and the policy's: {chain:?}");
        };
        assert_eq!(
            (detector.operator.as_str(), detector.seq),
            ("detector", seq)
        );
        assert_eq!(
            (policy.operator.as_str(), policy.seq),
            ("policy", action.header.seq)
        );
        assert!(policy.received_ns >= sent_ns, "{chain:?}");
        assert!(policy.sent_ns >= policy.received_ns, "{chain:?}");
        action
    };

    let first = infer();
    assert_eq!(first.action.len(), 3);
    let info = ask(&session, &flow, keys::POLICY_INFO, None);
    assert_eq!(info["model_id"], first.model_id.as_str(), "{info}");
    assert_eq!(info["inferences"], 1, "{info}");

    // A load: answered once the new model runs, so the very next action is its.
    let b = std::fs::read(models.join("b.onnx")).unwrap();
    let reply = ask(&session, &flow, keys::POLICY_LOAD, Some(b.clone()));
    assert_eq!(reply["ok"], true, "{reply}");
    let b_id = reply["model_id"].as_str().unwrap().to_owned();
    assert_ne!(b_id, first.model_id);
    assert_eq!(infer().model_id, b_id);
    let info = ask(&session, &flow, keys::POLICY_INFO, None);
    assert_eq!(info["model_id"], b_id.as_str(), "{info}");
    assert_eq!(info["swaps"], 1, "{info}");
    // The model that took over went out file and all, for the recorder to attach.
    // (The start model's may come first, if this test subscribed in time to see it.)
    let file = std::iter::from_fn(|| model_files.recv_timeout(WAIT).ok())
        .find(|file| file.model_id != first.model_id)
        .expect("no ModelFile after the swap");
    assert_eq!(file.model_id, b_id);
    assert_eq!(&file.onnx[..], &b[..]);
    assert_eq!(file.source, "hitl-flow policy load");

    // A bad model is refused with the reason; the running one stays.
    let bad = std::fs::read(models.join("wrong-shape.onnx")).unwrap();
    let reply = ask(&session, &flow, keys::POLICY_LOAD, Some(bad));
    assert_eq!(reply["ok"], false, "{reply}");
    assert!(
        reply["message"].as_str().unwrap().contains("shape [1, 9]"),
        "{reply}"
    );
    let reply = ask(&session, &flow, keys::POLICY_LOAD, None);
    assert_eq!(reply["ok"], false, "an empty load is refused: {reply}");
    assert_eq!(infer().model_id, b_id);
    let info = ask(&session, &flow, keys::POLICY_INFO, None);
    assert_eq!(info["refusals"], 2, "{info}");
    assert_eq!(info["inferences"], 3, "{info}");

    running.stop();
    let result = ended.recv_timeout(WAIT).expect("the policy did not stop");
    assert_eq!(result, Ok(()));
    let _ = std::fs::remove_dir_all(&models);
}
