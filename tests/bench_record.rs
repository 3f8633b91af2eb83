//! `hitl-bench record`, briefly: a 20 s soak of the shipped flow and two 5 s headroom
//! steps. Every count the report gives is the one in the run's real manifest, the accounting of
//! each headroom step closes (published = written + lost + dropped + unseen), and the
//! recordings read back by the Python `mcap` package (tests/python/recording_check.py) hold
//! what the manifests say.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    fs::File,
    path::{Path, PathBuf},
    process::{Command, Stdio},
    time::{Duration, Instant},
};

use hitl_flow_e2e::*;
use serde_json::Value;

fn read_json(path: &Path) -> Value {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn path(value: &Value) -> PathBuf {
    PathBuf::from(value.as_str().unwrap())
}

fn recording_check(run_dir: &Path, flow: &Path) {
    let output = Command::new(python())
        .arg(repo().join("tests/python/recording_check.py"))
        .arg(run_dir)
        .arg(flow)
        .output()
        .unwrap();
    let text = output_text(&output);
    assert!(output.status.success(), "recording_check failed:\n{text}");
}

/// Messages the manifest's files say were written, per input.
fn written(manifest: &Value, input: &str) -> u64 {
    manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|f| f["written"].get(input).and_then(Value::as_u64))
        .sum()
}

/// `hitl-bench`, which `cargo build --workspace` (scripts/test) builds beside `hitl-flow`; it
/// finds that `hitl-flow` for the flows it runs.
fn hitl_bench() -> PathBuf {
    let bench = bin().with_file_name("hitl-bench");
    assert!(
        bench.is_file(),
        "{} not found: run `cargo build -p hitl-flow -p hitl-bench` first (scripts/test does)",
        bench.display()
    );
    bench
}

/// Runs `hitl-bench ARGS` to its end, at most `timeout`; its exit status and its output
/// (stdout, then stderr), kept in `dir`.
fn run_bench(dir: &Path, args: &[&str], timeout: Duration) -> (bool, String) {
    let (out, err) = (dir.join("bench.out"), dir.join("bench.err"));
    let mut child = Command::new(hitl_bench())
        .args(args)
        .env("NO_COLOR", "1")
        // So that it finds the hitl-flow beside it, as a user's build does.
        .env_remove("HITL_FLOW_BIN")
        .stdin(Stdio::null())
        .stdout(File::create(&out).unwrap())
        .stderr(File::create(&err).unwrap())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + timeout;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(200)); // polling the exit, not timing the run
    };
    let text = |p: &Path| std::fs::read_to_string(p).unwrap_or_default();
    let output = format!("{}{}", text(&out), text(&err));
    let status = status.unwrap_or_else(|| panic!("did not exit within {timeout:?}:\n{output}"));
    (status.success(), output)
}

#[test]
fn a_short_soak_and_headroom_report_what_the_manifests_say() {
    let dir = temp_dir("bench-record");
    let report_path = dir.join("report.json");
    let port = free_port().to_string();
    let flow = repo().join("dataflows/sim-goto-tag.yaml");
    let args = [
        "record",
        "--flow",
        flow.to_str().unwrap(),
        "--duration",
        "20s",
        "--window",
        "5s",
        "--span",
        "5s",
        "--factors",
        "1,2",
        "--bisect",
        "0",
        "--port",
        &port,
        "--keep",
        "--json",
        report_path.to_str().unwrap(),
    ];
    let (success, output) = run_bench(&dir, &args, Duration::from_secs(300));
    assert!(success, "{output}");
    assert!(output.contains("(beside hitl-bench)"), "{output}");
    assert!(output.contains("| input | type | rate (Hz) |"), "{output}");
    assert!(output.contains("| k | achieved |"), "{output}");
    let report = read_json(&report_path);
    assert!(report["cores"].as_u64().unwrap() >= 1);
    assert!(report["disk_write_mb_s"].as_f64().unwrap() > 0.0);

    // The soak: each input's counts are its manifest's.
    let soak = &report["soak"];
    let run_dir = path(&soak["run_dir"]);
    let manifest = read_json(&run_dir.join("manifest.json"));
    assert_eq!(manifest["complete"], true);
    assert_eq!(soak["undecodable"], manifest["undecodable"]);
    let inputs = manifest["inputs"].as_object().unwrap();
    assert_eq!(soak["inputs"].as_object().unwrap().len(), inputs.len());
    for (name, input) in inputs {
        let reported = &soak["inputs"][name];
        for key in ["received", "lost", "dropped", "restarts"] {
            assert_eq!(reported[key], input[key], "{name}: {key}");
        }
        assert_eq!(
            reported["written"].as_u64(),
            Some(written(&manifest, name)),
            "{name}"
        );
    }
    // The camera, the IMU and the control loop were recorded, each rate its manifest's count
    // over the manifest's span (how fast is `hitl-bench`'s to say, not a test's: a loaded
    // machine's camera once ran at 9.6 Hz here).
    let seconds = soak["seconds"].as_f64().unwrap();
    assert!(seconds > 0.0, "{soak}");
    for input in ["sim/image", "sim/imu", "arbiter/tick"] {
        let received = inputs[input]["received"].as_u64().unwrap();
        assert!(received > 0, "{input} recorded nothing");
        let rate = soak["inputs"][input]["rate_hz"].as_f64().unwrap();
        let expected = received as f64 / seconds;
        assert!(
            (rate - expected).abs() <= 1e-6 * expected,
            "{input}: {rate} Hz, not {expected}"
        );
    }
    let cpu = soak["recorder"]["cpu_pct"].as_f64().unwrap();
    assert!(cpu > 0.0 && cpu < 200.0, "recorder CPU {cpu} %");
    assert!(soak["recorder"]["bytes_per_s"].as_f64().unwrap() > 0.0);
    recording_check(&run_dir, &path(&soak["flow_file"]));

    // The headroom: the load replayed the soak's recording; each step's counts are its
    // manifest's, and nothing published is unaccounted for.
    let headroom = &report["headroom"];
    assert!(headroom["sample_file"]
        .as_str()
        .unwrap()
        .starts_with(run_dir.to_str().unwrap()));
    assert!(headroom["channels"]["/sim/image"].is_array(), "{headroom}");
    let steps = headroom["steps"].as_array().unwrap();
    assert!(!steps.is_empty() && steps[0]["factor"] == 1.0, "{headroom}");
    for step in steps {
        let manifest = read_json(&path(&step["run_dir"]).join("manifest.json"));
        assert_eq!(manifest["complete"], true);
        let mut published_total = 0;
        for (input, reported) in step["inputs"].as_object().unwrap() {
            let seen = &manifest["inputs"][input];
            assert_eq!(reported["received"], seen["received"], "{input}");
            assert_eq!(reported["lost"], seen["lost"], "{input}");
            assert_eq!(reported["dropped"], seen["dropped"], "{input}");
            assert_eq!(
                reported["written"].as_u64(),
                Some(written(&manifest, input)),
                "{input}"
            );
            let count = |key: &str| reported[key].as_u64().unwrap();
            assert!(count("published") > 0, "{input}: nothing published");
            assert_eq!(
                count("published"),
                count("written") + count("lost") + count("dropped") + count("unseen"),
                "{input}: {reported}"
            );
            published_total += count("published");
        }
        assert_eq!(step["published"].as_u64(), Some(published_total));
        assert_eq!(
            step["zero_loss"].as_bool(),
            Some(step["written"] == step["published"] && step["undecodable"] == 0)
        );
    }
    recording_check(&path(&steps[0]["run_dir"]), &path(&steps[0]["flow_file"]));
    let _ = std::fs::remove_dir_all(report_path.parent().unwrap());
    let scratch = path(&soak["flow_file"]);
    let _ = std::fs::remove_dir_all(scratch.parent().unwrap());
}
