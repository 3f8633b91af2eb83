//! Recordings made by an earlier release read the same today: for each fixture under
//! tests/fixtures/recordings/ (made by its make.sh with that release's build), today's
//! `episodes` and `metrics` print what that release printed, and today's `export` holds the
//! same arrays (compared by tests/python/npz_equal_check.py with NumPy).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{path::Path, process::Command};

use hitl_flow_e2e::{bin, output_text, python, repo, temp_dir};

/// The fixtures: each a directory with `run/` and the outputs it gave.
fn fixtures() -> Vec<String> {
    let dir = repo().join("tests/fixtures/recordings");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("run/manifest.json").is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(
        !names.is_empty(),
        "no fixture recordings in {}",
        dir.display()
    );
    names
}

/// `hitl-flow ARGS` from the repository root, as make.sh ran it; its stdout.
fn hitl_flow(args: &[&str]) -> String {
    let output = Command::new(bin())
        .args(args)
        .current_dir(repo())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{args:?}: {}",
        output_text(&output)
    );
    String::from_utf8(output.stdout).unwrap()
}

fn expected(name: &str, file: &str) -> String {
    let path = repo()
        .join("tests/fixtures/recordings")
        .join(name)
        .join(file);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn an_older_releases_recordings_give_the_same_episodes_metrics_and_export() {
    for name in fixtures() {
        let run = format!("tests/fixtures/recordings/{name}/run");
        assert_eq!(
            hitl_flow(&["episodes", &run]),
            expected(&name, "episodes.txt"),
            "{name}: episodes"
        );
        assert_eq!(
            hitl_flow(&["metrics", &run]),
            expected(&name, "metrics.txt"),
            "{name}: metrics"
        );
        let out = temp_dir(&format!("old-recording-{name}")).join("export.npz");
        hitl_flow(&["export", &run, "--out", out.to_str().unwrap()]);
        let check = Command::new(python())
            .arg(repo().join("tests/python/npz_equal_check.py"))
            .arg(
                Path::new("tests/fixtures/recordings")
                    .join(&name)
                    .join("export.npz"),
            )
            .arg(&out)
            .current_dir(repo())
            .output()
            .unwrap();
        assert!(
            check.status.success(),
            "{name}: export: {}",
            output_text(&check)
        );
    }
}
