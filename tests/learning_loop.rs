//! The thesis's Algorithm 1 end to end, with every part real: the scripted human flies
//! demonstrations in the sim and the recorder keeps them; `hitl-train fit` trains the MLP on
//! them; the model is hot-swapped into a flow flying rollouts, where the scripted human takes
//! over whenever the policy drifts; `hitl-train loop` retrains from scratch after every episode
//! with an intervention and hot-swaps each new model in; `hitl-flow metrics` reports the run.
//! Both recordings are read back by the Python `mcap` package, and every seq of every recorded
//! output is in them.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    path::{Path, PathBuf},
    process::Command,
    time::Duration,
};

use hitl_flow_e2e::*;

/// `hitl-train` of the training environment (training/setup; `HITL_TRAIN` overrides).
fn hitl_train() -> PathBuf {
    std::env::var_os("HITL_TRAIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join(".venv-train/bin/hitl-train"))
}

fn recorder(dir: &str) -> String {
    format!(
        r#"  recorder:
    op: recorder
    inputs: {{ all: "**" }}
    params: {{ dir: {dir} }}
"#
    )
}

/// The one run directory under `dir`.
fn only_run(dir: &Path) -> PathBuf {
    let runs: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    runs.into_iter().next().unwrap()
}

fn manifest(run: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(run.join("manifest.json")).unwrap()).unwrap()
}

/// recording_check.py on `run`: its summary, with nothing lost or dropped anywhere.
fn every_seq_recorded(run: &Path, flow: &Path, episodes: u64) {
    let output = Command::new(python())
        .arg(repo().join("tests/python/recording_check.py"))
        .arg(run)
        .arg(flow)
        .args(["--episodes", &episodes.to_string()])
        .output()
        .unwrap();
    let text = output_text(&output);
    assert!(output.status.success(), "recording_check failed:\n{text}");
    let summary: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(summary["lost"], serde_json::json!({}), "{run:?}: {text}");
    assert_eq!(summary["dropped"], serde_json::json!({}), "{run:?}: {text}");
}

#[test]
fn demonstrations_train_a_policy_that_the_loop_retrains_after_every_intervention() {
    let dir = temp_dir("learning-loop");
    let train_env = |command: &mut Command| {
        command.env("HITL_FLOW_BIN", bin()).env("NO_COLOR", "1");
    };

    // 1. Demonstrations, recorded.
    let demos = write(
        &dir,
        "demos.yaml",
        &expert_flight(
            "loop-demos",
            "spawn_set: train, seed: 5",
            &recorder("demos"),
        ),
    );
    let mut up = Running::start(&["up", demos.to_str().unwrap(), "--episodes", "2"]);
    let status = up.wait_exit(Duration::from_secs(200));
    assert!(status.success(), "{}", up.output());
    let demos_run = only_run(&dir.join("demos"));
    every_seq_recorded(&demos_run, &demos, 2);

    // 2. A policy fitted on them.
    let first = dir.join("first.onnx");
    let mut fit = Command::new(hitl_train());
    fit.arg("fit").arg(&demos_run).arg("--out").arg(&first);
    train_env(&mut fit);
    let fitted = fit.output().unwrap();
    let text = output_text(&fitted);
    assert!(fitted.status.success(), "hitl-train fit failed:\n{text}");
    assert!(first.is_file(), "{text}");

    // 3. Rollouts under the loop. A fussy pilot takes over whenever the tag is 8° off the
    //    nose, so episodes with interventions come for sure.
    let name = "loop-rollouts";
    let rollouts = write(
        &dir,
        "rollouts.yaml",
        &(rollout_flight(
            name,
            "spawn_set: eval, seed: 3",
            "takeover_bearing_deg: 8.0, handback_bearing_deg: 7.0, handback_s: 0.2",
            // The loop trains beside the flow: on a loaded machine the camera → detector →
            // policy chain can stall past the 0.2 s default, which would end episodes early
            // (policy_stale) while the test is about what the loop learns from them.
            "policy_timeout_s: 1.0",
        ) + &recorder("rollouts")),
    );
    std::fs::create_dir_all(dir.join("rollouts")).unwrap();
    // The loop's `hitl-flow policy load` finds the flow through the router port.
    let port = free_port();
    let mut watch = Command::new(hitl_train());
    watch.env("HITL_ROUTER_PORT", port.to_string());
    watch
        .args(["loop", "--wait", "--flow", name, "--data"])
        .arg(&demos_run)
        .arg("--models-dir")
        .arg(dir.join("models"))
        .arg(dir.join("rollouts"));
    train_env(&mut watch);
    let mut looping = Collected::spawn(&mut watch, "loop ");
    // Importing PyTorch takes seconds (more on a loaded machine): the flow starts once the loop
    // can train, so its first retrain comes while there are episodes left to fly it.
    looping.wait_for("PyTorch ready", Duration::from_secs(180));

    let mut up = Running::start_on(port, &["up", rollouts.to_str().unwrap()]);
    up.wait_for("started 'policy'", Duration::from_secs(60));
    // The fitted model takes over from the shipped one, as any user would swap it in.
    let load = Command::new(bin())
        .args(["policy", "load", &format!("{name}/policy")])
        .arg(&first)
        .env("HITL_ROUTER_PORT", up.port.to_string())
        .output()
        .unwrap();
    assert!(load.status.success(), "{}", output_text(&load));
    // The flow flies until a retrained model has taken over and flown a whole episode.
    let loaded = looping.wait_for(
        &format!(") loaded into {name}/policy"),
        Duration::from_secs(400),
    );
    let id = loaded
        .split(", model ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .to_owned();
    up.wait_for(
        &format!("model {id} from hitl-flow policy load took over"),
        Duration::from_secs(30),
    );
    let started = up
        .seen
        .iter()
        .filter_map(|l| {
            l.split("episode ")
                .nth(1)?
                .split(" (rollout) started")
                .next()?
                .parse::<u64>()
                .ok()
        })
        .max()
        .unwrap_or(0);
    up.wait_for(
        &format!("episode {} ended", started + 1),
        Duration::from_secs(120),
    );
    up.signal(libc::SIGINT);
    let status = up.wait_exit(Duration::from_secs(60));
    assert!(status.success(), "{}", up.output());
    let ended = looping.wait_exit(Duration::from_secs(240));
    let log = looping.output();
    assert!(ended.success(), "hitl-train loop failed:\n{log}");

    // 4. The loop retrained after the episodes with interventions and the models flew.
    let run = only_run(&dir.join("rollouts"));
    let manifest = manifest(&run);
    let intervened: Vec<u64> = manifest["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["interventions"].as_u64().unwrap_or(0) > 0 && e["saved"] == true)
        .map(|e| e["id"].as_u64().unwrap())
        .collect();
    assert!(!intervened.is_empty(), "no intervention: {manifest}");
    let retrains = log
        .matches(" from scratch on all human data so far")
        .count();
    assert!(retrains >= 1, "no retrain:\n{log}");
    assert!(
        retrains <= intervened.len(),
        "{retrains} retrains for {intervened:?}:\n{log}"
    );
    let loaded: Vec<&str> = log
        .lines()
        .filter(|l| l.contains(&format!(") loaded into {name}/policy")))
        .filter_map(|l| l.split(", model ").nth(1)?.split(' ').next())
        .collect();
    assert!(!loaded.is_empty(), "no retrained model was loaded:\n{log}");
    for id in &loaded {
        assert!(
            manifest["models"].get(*id).is_some(),
            "model {id} was loaded but never flew: {}",
            manifest["models"]
        );
    }
    every_seq_recorded(&run, &rollouts, 1);

    // 5. The metrics of the run, and against the demonstrations.
    let metrics = Command::new(bin())
        .arg("metrics")
        .arg(&run)
        .output()
        .unwrap();
    let text = output_text(&metrics);
    assert!(metrics.status.success(), "{text}");
    assert!(text.contains("completion"), "{text}");
    eprintln!("{log}\n{text}");
}
