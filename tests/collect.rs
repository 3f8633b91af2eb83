//! Demonstration collection as `training/run` does it: the shipped dataflows/sim-collect.yaml,
//! where the scripted human flies demonstrations and the recorder keeps them, then `hitl-train
//! fit` on the run. The recording is read back by the Python `mcap` package, the model by ONNX
//! Runtime.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{process::Command, time::Duration};

use hitl_flow_e2e::*;

/// Per episode file, independently of the recorder and the export: its ControlTicks under
/// human control, all its ControlTicks, and the human ticks whose latest Features (by the
/// recorder's log time, at or before the tick) is valid — the samples training must take —
/// then the episode kinds the ticks state.
const COUNT_HUMAN_TICKS: &str = r#"
import json, sys
from mcap.reader import make_reader
for arg in sys.argv[1:]:
    episode, path = arg.split(":", 1)
    with open(path, "rb") as f:
        records = [(m.log_time, c.metadata.get("hitl.type"), json.loads(m.data))
                   for _, c, m in make_reader(f).iter_messages()
                   if c.metadata.get("hitl.type") in ("ControlTick", "Features")]
    # Features first on a tie: "at or before the tick".
    records.sort(key=lambda r: (r[0], r[1] != "Features"))
    valid, human, ticks, kinds, samples = False, 0, 0, set(), 0
    for _, kind, message in records:
        if kind == "Features":
            valid = bool(message["valid"])
            continue
        # A tick from just before the episode's start or after its end can reach the recorder
        # on the other side of the start or end event (they travel at different priorities)
        # and be filed with the episode; the manifest counts the episode's own.
        if message["episode_id"] != int(episode):
            continue
        ticks += 1
        kinds.add(message["episode_kind"])
        if message["source"] == "human":
            human += 1
            samples += valid
    print(human, ticks, samples, sorted(kinds))
"#;

/// The model hitl-train wrote: its contract, and ONNX Runtime gives finite sticks.
const CHECK_MODEL: &str = r#"
import json, sys
import numpy as np, onnxruntime
session = onnxruntime.InferenceSession(sys.argv[1], providers=["CPUExecutionProvider"])
meta = session.get_modelmeta().custom_metadata_map
assert json.loads(meta["hitl.contract"]) == {"input": {"name": "features", "shape": [1, 8]}, "output": {"name": "action", "shape": [1, 3]}}, meta
training = json.loads(meta["hitl.training"])
assert training["flows"] == ["sim-collect"] and training["episodes"] == 2, training
corners = np.array([[0.45, 0.45, 0.55, 0.45, 0.55, 0.55, 0.45, 0.55]], dtype=np.float32)
action = session.run(["action"], {"features": corners})[0]
assert action.shape == (1, 3) and np.isfinite(action).all(), action
print(training["human_samples"])
"#;

#[test]
fn sim_collect_records_demonstrations_and_hitl_train_fits_on_them() {
    let dir = temp_dir("collect");
    // The shipped flow file, its ../ paths made absolute so it runs from `dir` and its
    // recordings (`dir: recordings`, relative to the flow file) land there.
    let shipped = std::fs::read_to_string(repo().join("dataflows/sim-collect.yaml")).unwrap();
    let flow = write(
        &dir,
        "sim-collect.yaml",
        &shipped.replace("../", &format!("{}/", repo().display())),
    );
    let mut up = Running::start(&[
        "up",
        flow.to_str().unwrap(),
        "--episodes",
        "2",
        "--timeout",
        "90",
    ]);
    assert!(
        up.wait_exit(Duration::from_secs(120)).success(),
        "{}",
        up.output()
    );

    let run = std::fs::read_dir(dir.join("recordings"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("manifest.json").is_file())
        .expect("the recorder wrote a run with a manifest");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["flow"], "sim-collect");
    assert_eq!(manifest["complete"], true, "{manifest}");
    // The two flown, and possibly a third the arbiter began while `up` stopped the flow (the sim
    // already gone: aborted, with no observation, so nothing of it is trained on).
    let episodes = manifest["episodes"].as_array().unwrap();
    assert_eq!(
        episodes.first().map(|e| e["id"].clone()),
        Some(serde_json::json!(1)),
        "the recording lacks episode 1: the recorder was not subscribed yet when it started \
         (its `Started` event never reached it)\n{manifest}"
    );
    assert!((2..=3).contains(&episodes.len()), "{manifest}");
    let mut files: Vec<String> = Vec::new();
    for (i, episode) in episodes.iter().enumerate() {
        assert_eq!(episode["kind"], "demonstration", "{episode}");
        assert_eq!(episode["end"], "ended", "{episode}");
        assert_eq!(episode["saved"], true, "{episode}");
        if i < 2 {
            // Flown to a verdict (the expert reaches the tag, or on a starved machine hits
            // something): either way, human data.
            assert!(episode["human_samples"].as_u64().unwrap() > 50, "{episode}");
        } else {
            assert_eq!(episode["outcome"], "aborted", "{episode}");
        }
        files.push(format!(
            "{}:{}",
            episode["id"],
            run.join(episode["file"].as_str().unwrap()).display()
        ));
    }

    let counted = Command::new(python())
        .args(["-c", COUNT_HUMAN_TICKS])
        .args(&files)
        .output()
        .unwrap();
    let text = output_text(&counted);
    assert!(counted.status.success(), "{text}");
    let mut expected_samples = 0;
    // Episodes with a human tick that has a valid observation: what training counts. The third,
    // begun while `up` stopped the flow, has none when the sim was already gone, and a few when
    // its first frames were still on the way.
    let mut trained_episodes = 0;
    for (episode, line) in episodes.iter().zip(text.lines()) {
        let numbers: Vec<u64> = line
            .split(' ')
            .take(3)
            .map(|n| n.parse().unwrap())
            .collect();
        assert_eq!(
            numbers[0],
            episode["human_samples"].as_u64().unwrap(),
            "{line}"
        );
        assert_eq!(numbers[1], episode["ticks"].as_u64().unwrap(), "{line}");
        assert!(line.ends_with("['demonstration']"), "{line}");
        expected_samples += numbers[2];
        trained_episodes += u64::from(numbers[2] > 0);
    }
    assert!(expected_samples > 100, "{text}");

    // hitl-train fit on the run directory, through hitl-flow export.
    let hitl_train = repo().join(".venv-train/bin/hitl-train");
    assert!(
        hitl_train.exists(),
        "{} not found: run training/setup (scripts/test does)",
        hitl_train.display()
    );
    let model = dir.join("policy.onnx");
    let fit = Command::new(&hitl_train)
        .arg("fit")
        .arg(&run)
        .arg("--out")
        .arg(&model)
        .args(["--epochs", "50"])
        .env("HITL_FLOW_BIN", bin())
        .output()
        .unwrap();
    let text = output_text(&fit);
    eprintln!("{text}");
    assert!(fit.status.success(), "{text}");
    assert!(
        text.contains(&format!(
            "from {trained_episodes} episode(s) of 1 run(s) of flow 'sim-collect'"
        )),
        "{text}"
    );
    let checked = Command::new(python())
        .args(["-c", CHECK_MODEL])
        .arg(&model)
        .output()
        .unwrap();
    let samples = output_text(&checked);
    assert!(checked.status.success(), "{samples}");
    // Exactly the human ticks with a valid observation, as counted from the MCAP files above.
    let samples: u64 = samples.trim().parse().unwrap();
    assert_eq!(samples, expected_samples, "trained on {samples} samples");
    // The recording is some 100 MB; keep it only when the test fails.
    std::fs::remove_dir_all(&dir).unwrap();
}
