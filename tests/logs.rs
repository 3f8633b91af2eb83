//! Logs that outlive the terminal: `up` keeps every operator's lines in files, and
//! `hitl-flow logs` reads them back — after the flow ended, after an operator crashed, and
//! while a flow runs (`-f`).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    io::{BufRead, BufReader},
    process::{Command, Stdio},
    sync::mpsc,
    time::Duration,
};

use hitl_flow_e2e::{events::UpEvents, *};

const WAIT: Duration = Duration::from_secs(30);

fn logs(dir: &std::path::Path, args: &[&str]) -> (bool, String) {
    let output = Command::new(bin())
        .arg("logs")
        .args(args)
        .arg("--log-dir")
        .arg(dir)
        .output()
        .unwrap();
    (output.status.success(), output_text(&output))
}

#[test]
fn every_operator_log_is_kept_and_read_back_also_after_a_crash() {
    let dir = temp_dir("logs");
    let log_dir = dir.join("logs");
    let file = write(
        &dir,
        "kept.yaml",
        "\
name: kept
operators:
  ticker: { op: ticker, params: { rate_hz: 200, count: 50 } }
  sink: { op: sink, inputs: { tick: ticker/tick }, params: { expect: 50 } }
",
    );
    let mut up = Running::start(&[
        "up",
        file.to_str().unwrap(),
        "--until",
        "sink",
        "--log-dir",
        log_dir.to_str().unwrap(),
    ]);
    up.wait_for("logs in ", WAIT);
    up.wait_exit(WAIT);

    let (ok, listing) = logs(&log_dir, &["kept"]);
    assert!(ok, "{listing}");
    for name in ["hitl-flow", "sink", "ticker"] {
        assert!(
            listing.contains(&format!("\n  {name}")),
            "{name} missing:\n{listing}"
        );
    }
    let (ok, sink) = logs(&log_dir, &["kept/sink"]);
    assert!(ok, "{sink}");
    let done = sink
        .lines()
        .find(|l| l.contains("done: received 50 ticks in order"))
        .unwrap_or_else(|| panic!("no final line in the sink's log:\n{sink}"));
    // Each line carries its UTC time.
    assert!(
        done.starts_with("20") && done.contains('T') && done.contains('Z'),
        "{done}"
    );
    let (ok, launcher) = logs(&log_dir, &["kept/hitl-flow"]);
    assert!(ok && launcher.contains("stopped cleanly"), "{launcher}");

    // An operator that crashes leaves its last words, and the launcher's account of the end.
    let crashy = write(
        &dir,
        "crashy.yaml",
        "\
name: crashy
operators:
  crasher: { run: [sh, -c, 'echo last words before the crash >&2; exit 3'] }
",
    );
    let mut up = Running::start(&[
        "up",
        crashy.to_str().unwrap(),
        "--log-dir",
        log_dir.to_str().unwrap(),
    ]);
    assert!(!up.wait_exit(WAIT).success(), "{}", up.output());
    let (ok, crasher) = logs(&log_dir, &["crashy/crasher"]);
    assert!(
        ok && crasher.contains("last words before the crash"),
        "{crasher}"
    );
    let (ok, launcher) = logs(&log_dir, &["crashy/hitl-flow"]);
    assert!(
        ok && launcher.contains("'crasher' failed: exited with code 3"),
        "{launcher}"
    );

    let (ok, text) = logs(&log_dir, &["kept/nobody"]);
    assert!(
        !ok && text.contains("no log of 'nobody'") && text.contains("sink"),
        "{text}"
    );
    let (ok, text) = logs(&log_dir, &["unknown-flow"]);
    assert!(
        !ok && text.contains("no logs of flow 'unknown-flow'"),
        "{text}"
    );
}

#[test]
fn follow_prints_lines_as_a_running_flow_writes_them() {
    let dir = temp_dir("logs-follow");
    let log_dir = dir.join("logs");
    let file = write(
        &dir,
        "followed.yaml",
        "\
name: followed
operators:
  ticker: { op: ticker, params: { rate_hz: 50 } }
  sink: { op: sink, inputs: { tick: ticker/tick }, params: { report_every_s: 0.2 } }
",
    );
    let mut up = UpEvents::start(&[
        "up",
        file.to_str().unwrap(),
        "--log-dir",
        log_dir.to_str().unwrap(),
    ]);
    up.started("sink", WAIT);
    let mut follow = Command::new(bin())
        .args(["logs", "followed/sink", "-f", "--log-dir"])
        .arg(&log_dir)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let (tx, lines) = mpsc::sync_channel(1024);
    let stdout = follow.stdout.take().unwrap();
    std::thread::Builder::new()
        .name("follow".into())
        .spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    return;
                }
            }
        })
        .unwrap();
    // Progress lines keep coming while the flow runs: two different ones prove it follows.
    let mut seen = Vec::new();
    while seen.len() < 2 {
        let line = lines
            .recv_timeout(WAIT)
            .unwrap_or_else(|_| panic!("nothing followed; got {seen:?}\n{}", up.output()));
        if line.contains("received ") && !seen.contains(&line) {
            seen.push(line);
        }
    }
    follow.kill().unwrap();
    follow.wait().unwrap();
    up.signal(libc::SIGINT);
    assert!(up.wait_exit(WAIT).success(), "{}", up.output());
}
