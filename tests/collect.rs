//! Demonstration collection (training/collect.py) in a real flow: the scripted human flies two
//! episodes and the dataset that comes out pairs 8 tag features with quantised sticks.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{process::Command, time::Duration};

use hitl_flow_e2e::*;

#[test]
fn collect_writes_features_paired_with_quantised_sticks() {
    let dir = temp_dir("collect");
    let out = dir.join("demos.npz");
    let collect = format!(
        r#"  collect:
    run: [{python}, {script}]
    inputs: {{ features: apriltag/features, human: expert/human, episode: arbiter/episode }}
    params: {{ out: {out} }}
"#,
        python = python().display(),
        script = repo().join("training/collect.py").display(),
        out = out.display()
    );
    let flow = write(
        &dir,
        "collect.yaml",
        &expert_flight("collect", "spawn_set: train, seed: 5", &collect),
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
    let check = r#"
import sys
import numpy as np
d = np.load(sys.argv[1])
f, a, e = d["features"], d["actions"], d["episodes"]
assert f.shape[1] == 8 and a.shape[1] == 3 and len(f) == len(a) == len(e), (f.shape, a.shape, e.shape)
assert len(f) > 50, len(f)
assert ((f >= 0) & (f <= 1)).all(), "corners are normalised"
assert set(np.unique(a)) <= {-0.5, 0.0, 0.5}, np.unique(a)
assert (a[:, 0] == 0.5).mean() > 0.5, "mostly flying forward"
assert set(np.unique(e)) == {1, 2}, np.unique(e)
print(f"{len(f)} samples, episodes {sorted(set(e.tolist()))}")
"#;
    let result = Command::new(python())
        .args(["-c", check])
        .arg(&out)
        .output()
        .unwrap();
    let text = output_text(&result);
    eprintln!("{text}");
    assert!(result.status.success(), "{text}");
}
