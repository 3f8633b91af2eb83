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
    path::{Path, PathBuf},
    process::Command,
    time::{Duration, Instant},
};

use hitl_flow_e2e::*;
use hitl_schemas::{Features, PolicyAction};
use zenoh::Wait;

const SWAPS: usize = 100;
/// An action later than this after its camera frame was taken counts as late (3 frames at 30 Hz).
const LATE_MS: f64 = 100.0;

fn models(dir: &Path) -> PathBuf {
    let models = dir.join("models");
    let status = Command::new(python())
        .arg(repo().join("tests/fixtures/models/make_models.py"))
        .arg(&models)
        .status()
        .unwrap();
    assert!(status.success());
    models
}

fn policy(port: u16, args: &[&str]) -> (bool, String) {
    let out = Command::new(bin())
        .arg("policy")
        .args(args)
        .env("HITL_ROUTER_PORT", port.to_string())
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

#[test]
fn a_hundred_swaps_under_load_miss_nothing_and_bad_models_are_refused() {
    let dir = temp_dir("policy-swap");
    let models = models(&dir);
    let world = repo().join("configs/worlds/goto-tag.yaml");
    let flow = write(
        &dir,
        "swap.yaml",
        &format!(
            r#"
name: swap
operators:
  sim:
    op: sim
    inputs: {{ command: expert/command, episode: task/episode }}
    params: {{ world: {world}, spawn_set: eval, seed: 3 }}
  apriltag:
    op: apriltag
    inputs: {{ image: sim/image }}
  expert:
    op: expert
    inputs: {{ pose: sim/pose, target: sim/target, episode: task/episode }}
  task:
    op: task
    inputs: {{ features: apriltag/features, state: sim/state }}
  policy:
    op: policy
    inputs: {{ features: apriltag/features }}
    params: {{ model: {model} }}
"#,
            world = world.display(),
            model = models.join("a.onnx").display()
        ),
    );
    let mut up = Running::start(&["up", flow.to_str().unwrap()]);
    up.wait_for("policy |", Duration::from_secs(30));
    up.wait_for("model ", Duration::from_secs(30));

    let config = zenoh::Config::from_json5(&format!(
        r#"{{ mode: "client", connect: {{ endpoints: ["tcp/127.0.0.1:{}"] }}, scouting: {{ multicast: {{ enabled: false }} }} }}"#,
        up.port
    ))
    .unwrap();
    let session = zenoh::open(config).wait().unwrap();
    let big = || zenoh::handlers::FifoChannel::new(100_000);
    let features = session
        .declare_subscriber("hitl/swap/apriltag/features")
        .with(big())
        .wait()
        .unwrap();
    let actions = session
        .declare_subscriber("hitl/swap/policy/action")
        .with(big())
        .wait()
        .unwrap();
    actions
        .recv_timeout(Duration::from_secs(30))
        .unwrap()
        .expect("no action within 30 s");

    // 100 swaps, alternating two models.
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

    // Let the flow answer the frames in flight, then stop it and account for every frame.
    let mut by_seq: BTreeMap<u64, Features> = BTreeMap::new();
    let mut answers: Vec<PolicyAction> = Vec::new();
    let settle = Instant::now() + Duration::from_millis(500);
    while Instant::now() < settle {
        while let Ok(Some(s)) = features.try_recv() {
            let f: Features = hitl_schemas::decode(&s.payload().to_bytes()).unwrap();
            by_seq.insert(f.header.seq, f);
        }
        while let Ok(Some(s)) = actions.try_recv() {
            answers.push(hitl_schemas::decode(&s.payload().to_bytes()).unwrap());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    up.signal(libc::SIGINT);
    assert!(
        up.wait_exit(Duration::from_secs(30)).success(),
        "{}",
        up.output()
    );

    // Every frame between the first and the last answer got exactly one answer.
    let (first, last) = (answers[0].input_seq, answers[answers.len() - 1].input_seq);
    let mut answered: BTreeMap<u64, usize> = BTreeMap::new();
    for a in &answers {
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
        frames.len() > 300,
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

    // On time: from the camera frame's stamp to the action's.
    let mut delays: Vec<f64> = answers
        .iter()
        .filter_map(|a| {
            by_seq
                .get(&a.input_seq)
                .map(|f| (a.header.stamp_ns.saturating_sub(f.header.stamp_ns)) as f64 / 1e6)
        })
        .collect();
    delays.sort_by(f64::total_cmp);
    let (p50, worst) = (delays[delays.len() / 2], delays[delays.len() - 1]);
    let switches = answers
        .windows(2)
        .filter(|w| w[0].model_id != w[1].model_id)
        .count();
    eprintln!(
        "{} frames answered, {switches} model switches seen; frame → action p50 {p50:.1} ms, worst {worst:.1} ms",
        frames.len()
    );
    assert!(
        worst <= LATE_MS,
        "late action: {worst:.1} ms after its frame"
    );
    assert!(
        switches >= SWAPS - 2,
        "only {switches} model switches in the action stream"
    );
}

#[test]
fn a_missing_onnx_runtime_is_reported_with_the_fix() {
    let dir = temp_dir("no-ort");
    let world = repo().join("configs/worlds/goto-tag.yaml");
    let flow = write(
        &dir,
        "no-ort.yaml",
        &format!(
            r#"
name: no-ort
operators:
  sim:
    op: sim
    params: {{ world: {world} }}
  apriltag:
    op: apriltag
    inputs: {{ image: sim/image }}
  policy:
    op: policy
    inputs: {{ features: apriltag/features }}
    params: {{ model: {model} }}
    env: {{ ORT_DYLIB_PATH: /nonexistent/libonnxruntime.so }}
"#,
            world = world.display(),
            model = repo().join("policies/goto-tag.onnx").display()
        ),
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
