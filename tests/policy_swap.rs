//! Hot-swap under load: while the simulated flow runs at full rate, 100 models are swapped into
//! the policy operator with `hitl-flow policy load`, and every feature vector still gets exactly
//! one action, on time. Then each kind of bad model is refused with its reason and the running
//! model stays. Real Zenoh, ONNX Runtime and detector; models from make_models.py.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    collections::BTreeMap,
    process::Command,
    time::{Duration, Instant},
};

use hitl_flow_e2e::{events::UpEvents, *};
use hitl_schemas::{Features, PolicyAction};
use zenoh::Wait;

const SWAPS: usize = 100;

fn policy(port: u16, args: &[&str]) -> (bool, String) {
    let out = Command::new(bin())
        .arg("policy")
        .args(args)
        .env("HITL_ROUTER_PORT", port.to_string())
        .output()
        .unwrap();
    let text = output_text(&out);
    (out.status.success(), text)
}

/// Samples with the time they arrived here (CLOCK_REALTIME ns), taken in Zenoh's callback.
type Arrivals = std::sync::mpsc::Receiver<(u64, zenoh::sample::Sample)>;

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// Everything the test saw of the features and actions, by subscription.
struct Watch {
    features: Arrivals,
    actions: Arrivals,
    /// Features by seq, with their arrival time.
    by_seq: BTreeMap<u64, (u64, Features)>,
    /// Actions with their arrival time.
    answers: Vec<(u64, PolicyAction)>,
}

impl Watch {
    /// Takes in what both subscriptions hold until an action satisfies `done`.
    fn until(&mut self, done: &dyn Fn(&PolicyAction) -> bool, what: &str) {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            while let Ok((t, s)) = self.features.try_recv() {
                let f: Features = hitl_schemas::decode(&s.payload().to_bytes()).unwrap();
                self.by_seq.insert(f.header.seq, (t, f));
            }
            match self.actions.recv_timeout(Duration::from_millis(50)) {
                Ok((t, s)) => {
                    let a: PolicyAction = hitl_schemas::decode(&s.payload().to_bytes()).unwrap();
                    let hit = done(&a);
                    self.answers.push((t, a));
                    if hit {
                        return;
                    }
                }
                _ => assert!(Instant::now() < deadline, "no action {what} within 30 s"),
            }
        }
    }
}

#[test]
fn a_hundred_swaps_under_load_miss_nothing_and_bad_models_are_refused() {
    let dir = temp_dir("policy-swap");
    let models = fixture_models(&dir);
    let policy_op = format!(
        "  policy:\n    op: policy\n    inputs: {{ features: apriltag/features }}\n    params: {{ model: {} }}\n",
        models.join("a.onnx").display()
    );
    let flow = write(
        &dir,
        "swap.yaml",
        &expert_flight("swap", "spawn_set: eval, seed: 3", &policy_op),
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap()]);
    up.ready("policy", Duration::from_secs(30));

    let session = client(up.port);
    let arrivals = |key: &str| {
        // Drained all along; bounded so a stalled test cannot grow without end.
        let (tx, rx) = std::sync::mpsc::sync_channel(1 << 16);
        let subscriber = session
            .declare_subscriber(key)
            .callback(move |sample| {
                let _ = tx.try_send((now_ns(), sample));
            })
            .wait()
            .unwrap();
        (subscriber, rx)
    };
    let (_features_sub, features) = arrivals("hitl/swap/apriltag/features");
    let (_actions_sub, actions) = arrivals("hitl/swap/policy/action");
    let mut watch = Watch {
        features,
        actions,
        by_seq: BTreeMap::new(),
        answers: Vec::new(),
    };
    watch.until(&|_| true, "at all");

    // 100 swaps, alternating two models; each waits for the first action of the new model, so
    // every swap lands between two inferences of a running flow.
    let started = Instant::now();
    let mut last_id = String::new();
    for i in 0..SWAPS {
        let model = models.join(if i % 2 == 0 { "b.onnx" } else { "a.onnx" });
        let (ok, text) = policy(up.port, &["load", "swap/policy", model.to_str().unwrap()]);
        assert!(ok, "swap {i}: {text}");
        last_id = text
            .split("model ")
            .nth(1)
            .unwrap()
            .split(' ')
            .next()
            .unwrap()
            .to_owned();
        let id = last_id.clone();
        watch.until(&move |a| a.model_id == id, "from the new model");
    }
    eprintln!("{SWAPS} swaps in {:.1} s", started.elapsed().as_secs_f64());

    // Refusals, each with its reason; the running model stays.
    for (file, reason) in [
        (
            "wrong-shape.onnx",
            "has shape [1, 9]; the contract wants [1, 8]",
        ),
        ("truncated.onnx", "not a loadable ONNX model"),
        ("nan.onnx", "outputs NaN on the probe input"),
        ("not-onnx.onnx", "not a loadable ONNX model"),
    ] {
        let (ok, text) = policy(
            up.port,
            &["load", "swap/policy", models.join(file).to_str().unwrap()],
        );
        assert!(!ok, "{file} was accepted: {text}");
        assert!(
            text.contains("refused") && text.contains(reason),
            "{file}: {text}"
        );
    }
    let (ok, info) = policy(up.port, &["info", "swap/policy"]);
    assert!(ok, "{info}");
    let info: serde_json::Value = serde_json::from_str(&info).unwrap();
    assert_eq!(info["model_id"], last_id.as_str(), "{info}");
    assert_eq!(info["swaps"], SWAPS as u64, "{info}");
    assert_eq!(info["refusals"], 4, "{info}");
    // More frames after the refusals, still answered by the last good model.
    let seen = watch.answers.len();
    let first_after = watch.by_seq.keys().next_back().copied().unwrap_or(0) + 5;
    watch.until(&move |a| a.input_seq >= first_after, "after the refusals");
    assert!(watch.answers[seen..]
        .iter()
        .all(|(_, a)| a.model_id == last_id));
    let Watch {
        by_seq, answers, ..
    } = watch;
    up.signal(libc::SIGINT);
    assert!(
        up.wait_exit(Duration::from_secs(30)).success(),
        "{}",
        up.output()
    );

    // Every frame between the first and the last answer got exactly one answer.
    let actions: Vec<&PolicyAction> = answers.iter().map(|(_, a)| a).collect();
    let (first, last) = (actions[0].input_seq, actions[actions.len() - 1].input_seq);
    let mut answered: BTreeMap<u64, usize> = BTreeMap::new();
    for a in &actions {
        *answered.entry(a.input_seq).or_default() += 1;
    }
    let frames: Vec<u64> = by_seq
        .keys()
        .copied()
        .filter(|s| (first..=last).contains(s))
        .collect();
    let missed: Vec<&u64> = frames
        .iter()
        .filter(|s| !answered.contains_key(s))
        .collect();
    let doubled: Vec<(&u64, &usize)> = answered.iter().filter(|(_, n)| **n > 1).collect();
    assert!(
        frames.len() > SWAPS,
        "only {} frames under load",
        frames.len()
    );
    assert!(
        missed.is_empty(),
        "{} of {} frames got no action: {missed:?}",
        missed.len(),
        frames.len()
    );
    assert!(doubled.is_empty(), "answered twice: {doubled:?}");

    // On time: the policy's hop, from the feature vector's arrival to its action's (both seen
    // here), and for information the whole pipeline from the camera frame's stamp.
    let ms = |ns: u64| ns as f64 / 1e6;
    let mut hop: Vec<f64> = Vec::new();
    let mut pipeline: Vec<f64> = Vec::new();
    for (arrived, a) in &answers {
        if let Some((f_arrived, f)) = by_seq.get(&a.input_seq) {
            hop.push(ms(arrived.saturating_sub(*f_arrived)));
            pipeline.push(ms(a.header.stamp_ns.saturating_sub(f.header.stamp_ns)));
        }
    }
    hop.sort_by(f64::total_cmp);
    pipeline.sort_by(f64::total_cmp);
    let (p50, worst) = (hop[hop.len() / 2], hop[hop.len() - 1]);
    let switches = actions
        .windows(2)
        .filter(|w| w[0].model_id != w[1].model_id)
        .count();
    eprintln!(
        "{} frames answered, {switches} model switches; features → action p50 {p50:.2} ms, worst {worst:.2} ms; camera frame → action p50 {:.1} ms",
        frames.len(),
        pipeline[pipeline.len() / 2]
    );
    // Kept up: the actions answer the frames in the order they came, none overtaken by a later
    // one while a swap was loading. (How fast: a benchmark's business, docs/benchmarks.md
    // "Policy inference"; a timed assertion here would only measure the machine's load.)
    let order: Vec<u64> = actions.iter().map(|a| a.input_seq).collect();
    assert!(
        order.windows(2).all(|w| w[0] < w[1]),
        "actions out of frame order: {order:?}"
    );
    assert_eq!(switches, SWAPS, "model switches in the action stream");
}

#[test]
fn a_missing_onnx_runtime_is_reported_with_the_fix() {
    let dir = temp_dir("no-ort");
    let policy_lines = format!(
        "    params: {{ model: {} }}\n    env: {{ ORT_DYLIB_PATH: /nonexistent/libonnxruntime.so }}",
        repo().join("policies/goto-tag.onnx").display()
    );
    let flow = write(
        &dir,
        "no-ort.yaml",
        &policy_flight("no-ort", "{}", "", &policy_lines),
    );
    let mut up = Running::start(&["up", flow.to_str().unwrap(), "--timeout", "60"]);
    let status = up.wait_exit(Duration::from_secs(90));
    let output = up.output();
    assert_eq!(status.code(), Some(3), "{output}");
    assert!(
        output.contains("cannot load ONNX Runtime from /nonexistent/libonnxruntime.so")
            && output.contains("scripts/setup"),
        "{output}"
    );
}

#[test]
fn a_watched_directory_runs_the_newest_valid_model() {
    let dir = temp_dir("policy-watch");
    let models = fixture_models(&dir);
    let incoming = dir.join("incoming");
    std::fs::create_dir_all(&incoming).unwrap();
    let policy_lines = format!("    params: {{ watch: {} }}", incoming.display());
    let flow = write(
        &dir,
        "watch.yaml",
        &policy_flight("watch", "{}", "", &policy_lines),
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap()]);
    up.ready("policy", Duration::from_secs(30));
    // Drops a model in as a finished file (written elsewhere, then renamed), as docs advise.
    let drop_in = |name: &str| {
        let staged = dir.join(format!("{name}.staged"));
        std::fs::copy(models.join(name), &staged).unwrap();
        std::fs::rename(&staged, incoming.join(name)).unwrap();
    };
    let info_until = |want: &dyn Fn(&serde_json::Value) -> bool| -> serde_json::Value {
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let (ok, text) = policy(up.port, &["info", "watch/policy"]);
            if ok {
                let info: serde_json::Value = serde_json::from_str(&text).unwrap();
                if want(&info) {
                    return info;
                }
                assert!(
                    Instant::now() < deadline,
                    "policy info never showed it: {info}"
                );
            }
            assert!(Instant::now() < deadline, "no policy info: {text}");
            std::thread::sleep(Duration::from_millis(100));
        }
    };
    drop_in("a.onnx");
    info_until(&|i| i["source"].as_str().is_some_and(|s| s.ends_with("a.onnx")));
    drop_in("wrong-shape.onnx");
    let info = info_until(&|i| i["refusals"] == 1);
    assert!(
        info["source"].as_str().unwrap().ends_with("a.onnx"),
        "{info}"
    );
    assert!(
        info["last_refusal"]
            .as_str()
            .unwrap()
            .contains("shape [1, 9]"),
        "{info}"
    );
    drop_in("b.onnx");
    info_until(&|i| i["source"].as_str().is_some_and(|s| s.ends_with("b.onnx")));
    up.signal(libc::SIGINT);
    assert!(
        up.wait_exit(Duration::from_secs(30)).success(),
        "{}",
        up.output()
    );
}
