//! `hitl-flow episodes` and `hitl-flow metrics` on a real recording: the scripted human flies
//! demonstrations with the recorder on, then the tools' table and numbers are checked against
//! the flight's own summary and against SPL computed independently from the MCAP files by the
//! Python `mcap` package (tests/python/spl_check.py).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{path::Path, process::Command, time::Duration};

use hitl_flow_e2e::*;

const EPISODES: u64 = 2;

fn tool(args: &[&str]) -> String {
    let output = Command::new(bin()).args(args).output().unwrap();
    let text = output_text(&output);
    assert!(output.status.success(), "{args:?}:\n{text}");
    String::from_utf8_lossy(&output.stdout).into_owned()
}

/// The value of a metrics table row (`| name | value |`).
fn row<'a>(table: &'a str, name: &str) -> &'a str {
    table
        .lines()
        .find(|l| l.starts_with(&format!("| {name} |")))
        .and_then(|l| l.split('|').nth(2))
        .map(str::trim)
        .unwrap_or_else(|| panic!("no row '{name}' in:\n{table}"))
}

#[test]
fn episodes_and_metrics_read_a_real_recording() {
    let dir = temp_dir("metrics");
    let recordings = dir.join("recordings");
    let recorder = format!(
        "  recorder: {{ op: recorder, inputs: {{ all: \"**\" }}, params: {{ dir: {} }} }}\n",
        recordings.display()
    );
    let file = write(
        &dir,
        "metrics.yaml",
        &expert_flight("metrics", "spawn_set: eval, seed: 5", &recorder),
    );
    let episodes = EPISODES.to_string();
    let mut up = Running::start(&["up", file.to_str().unwrap(), "--episodes", &episodes]);
    assert!(
        up.wait_exit(Duration::from_secs(240)).success(),
        "{}",
        up.output()
    );
    let (summary, _, successes) = episode_summary(&up.output());

    let table = tool(&["episodes", recordings.to_str().unwrap()]);
    let rows: Vec<&str> = table
        .lines()
        .filter(|l| l.contains("| demonstration |"))
        .collect();
    assert!(rows.len() as u64 >= EPISODES, "{table}");
    assert_eq!(
        rows.iter().filter(|l| l.contains("| success |")).count() as u64,
        successes,
        "{table}\n{summary}"
    );

    let run = std::fs::read_dir(&recordings)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.join("manifest.json").is_file())
        .unwrap();
    let metrics = tool(&["metrics", run.to_str().unwrap()]);
    assert_eq!(row(&metrics, "episodes judged by the task"), episodes);
    assert!(
        row(&metrics, "task completion").ends_with(&format!("({successes}/{EPISODES})")),
        "{metrics}"
    );
    // Demonstrations: the human flies (nearly) every tick.
    let human: f64 = row(&metrics, "ticks under human control")
        .trim_end_matches(" %")
        .parse()
        .unwrap();
    assert!(human > 90.0, "{metrics}");

    // SPL as the Python mcap package reads the same files.
    let independent = Command::new(python())
        .arg(repo().join("tests/python/spl_check.py"))
        .arg(&run)
        .output()
        .unwrap();
    let text = output_text(&independent);
    assert!(independent.status.success(), "{text}");
    let json: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&independent.stdout).trim()).unwrap();
    assert_eq!(json["judged"], EPISODES, "{text}");
    assert_eq!(json["successes"], successes, "{text}");
    let spl: f64 = row(&metrics, "SPL").parse().unwrap();
    let python_spl = json["spl"].as_f64().unwrap();
    assert!(
        (spl - python_spl).abs() < 1e-3,
        "SPL {spl} vs Python {python_spl}"
    );
    if successes > 0 {
        assert!(spl > 0.0 && spl <= 1.0, "{metrics}");
    }

    // Compared with itself: the same numbers, and a test that sees no difference.
    let compared = tool(&[
        "metrics",
        run.to_str().unwrap(),
        "--compare",
        recordings.to_str().unwrap(),
    ]);
    assert!(
        compared.contains("z = 0.000, p = 1.0000") || compared.contains("not defined"),
        "{compared}"
    );
    assert!(no_manifest_is_a_clear_error(&dir));
}

fn no_manifest_is_a_clear_error(dir: &Path) -> bool {
    let output = Command::new(bin())
        .args(["metrics", dir.join("nowhere").to_str().unwrap()])
        .output()
        .unwrap();
    let text = output_text(&output);
    !output.status.success() && text.contains("cannot read")
}
