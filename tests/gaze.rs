//! Gaze end to end (docs/devices/gaze.md): an eye tracker's samples through the `gaze` source and
//! the `gaze_filter` into a recording, read back by the independent Python `mcap` package
//! (tests/python/gaze_check.py) and set beside the truth.
//!
//! - A real LSL outlet (pylsl, loopback only, 120 Hz, a seeded trace of known fixations,
//!   saccades and blinks) → `gaze` (Python, `lsl:`) → `gaze_filter` → recorder: every sample
//!   arrives, in order, valid exactly where the outlet's was; blinks invalid; most fixation
//!   samples found.
//! - The scripted pilot's gaze (the expert flying the sim, `gaze_hz: 120`) → `gaze_filter`,
//!   its truth recorded beside: most of its fixation samples found (95–97 %), every blink
//!   rejected.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{path::Path, process::Command, time::Duration};

use hitl_flow_e2e::{events::FlowEvent, events::UpEvents, process::Collected, *};
use hitl_schemas::{encode, Gaze, Header};
use serde_json::Value;
use zenoh::Wait;

/// The check script's summary of a run directory.
fn check(run_dir: &Path, raw: &str, filtered: &str, truth: (&str, &str)) -> Value {
    let out = Command::new(python())
        .arg(repo().join("tests/python/gaze_check.py"))
        .arg(run_dir)
        .args(["--raw", raw, "--filtered", filtered, truth.0, truth.1])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", output_text(&out));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", output_text(&out)))
}

/// Ctrl-C to `up` once the source is done; the flow must stop cleanly.
fn stop_cleanly(up: &mut UpEvents) {
    up.signal(libc::SIGINT);
    assert!(
        up.wait_exit(Duration::from_secs(60)).success(),
        "{}",
        up.output()
    );
}

fn count(summary: &Value, truth: &str, got: &str) -> u64 {
    summary["confusion"][truth][got].as_u64().unwrap_or(0)
}

fn total(summary: &Value, truth: &str) -> u64 {
    summary["confusion"][truth]
        .as_object()
        .map_or(0, |labels| labels.values().filter_map(Value::as_u64).sum())
}

#[test]
fn lsl_gaze_arrives_whole_in_order_and_labelled() {
    let dir = temp_dir("gaze-lsl");
    let stream = format!("hitl-test-{}", std::process::id());
    let flow = write(
        &dir,
        "gaze.yaml",
        &format!(
            r#"
name: gaze-lsl
operators:
  gaze:
    run: [{python}, {repo}/operators/gaze/gaze.py]
    outputs: {{ raw: Gaze }}
    params: {{ source: "lsl:{stream}", lsl_config: {repo}/configs/lsl/loopback.cfg }}
  gaze_filter:
    op: gaze_filter
    inputs: {{ raw: gaze/raw }}
  recorder:
    op: recorder
    inputs: {{ raw: gaze/raw, filtered: gaze_filter/gaze }}
    params: {{ dir: runs }}
"#,
            python = python().display(),
            repo = repo().display(),
        ),
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--timeout", "120"]);
    up.wait(
        "the recorder ready",
        Duration::from_secs(60),
        |e| matches!(e, FlowEvent::OperatorReady { operator } if operator == "recorder"),
    );
    let truth = dir.join("truth.csv");
    let mut outlet = Collected::spawn(
        Command::new(python())
            .arg(repo().join("tests/python/lsl_gaze_outlet.py"))
            .args(["--name", &stream, "--duration", "8", "--channels", "3"])
            .arg("--truth")
            .arg(&truth)
            .env("LSLAPICFG", repo().join("configs/lsl/loopback.cfg")),
        "outlet",
    );
    outlet.wait_for("pushed 960 samples", Duration::from_secs(60));
    stop_cleanly(&mut up);

    let summary = check(
        &dir.join("runs"),
        "gaze/raw",
        "gaze_filter/gaze",
        ("--truth-csv", truth.to_str().unwrap()),
    );
    println!("{summary}");
    assert_eq!(summary["truth"], 960, "{summary}");
    assert_eq!(
        summary["raw"], 960,
        "every pushed sample arrives: {summary}"
    );
    assert_eq!(summary["validity_matches"], 960, "{summary}");
    assert_eq!(summary["filtered"], 960, "one label per sample: {summary}");
    assert_eq!(summary["same_order"], true, "{summary}");
    let blinks = total(&summary, "invalid");
    assert!(blinks > 0, "the seeded trace has blinks: {summary}");
    assert_eq!(count(&summary, "invalid", "invalid"), blinks, "{summary}");
    let fixation = total(&summary, "fixation");
    let found = count(&summary, "fixation", "fixation");
    assert!(
        found * 100 >= fixation * 90,
        "{found} of {fixation} fixation samples: {summary}"
    );
    assert_eq!(count(&summary, "saccade", "fixation"), 0, "{summary}");
}

#[test]
fn the_filter_finds_the_scripted_pilots_fixations_and_rejects_every_blink() {
    let dir = temp_dir("gaze-scripted");
    let more = "  gaze_filter:
    op: gaze_filter
    inputs: { raw: expert/gaze }
  recorder:
    op: recorder
    inputs: { all: \"**\" }
    params: { dir: runs }
";
    let flow = expert_flight("gaze-scripted", "spawn_set: eval, seed: 3", more).replace(
        "    inputs: { pose: sim/pose, target: sim/target, episode: arbiter/episode }\n",
        "    inputs: { pose: sim/pose, target: sim/target, episode: arbiter/episode }\n    params: { gaze_hz: 120, blink_rate_hz: 0.5 }\n",
    );
    assert!(
        flow.contains("gaze_hz"),
        "the expert's block changed: {flow}"
    );
    let file = write(&dir, "flow.yaml", &flow);
    let mut up = UpEvents::start(&[
        "up",
        file.to_str().unwrap(),
        "--episodes",
        "2",
        "--timeout",
        "120",
    ]);
    assert!(
        up.wait_exit(Duration::from_secs(180)).success(),
        "{}",
        up.output()
    );

    let summary = check(
        &dir.join("runs"),
        "expert/gaze",
        "gaze_filter/gaze",
        ("--truth-topic", "expert/gaze_truth"),
    );
    println!("{summary}");
    let raw = summary["raw"].as_u64().unwrap();
    assert!(raw > 600, "seconds of gaze at 120 Hz: {summary}");
    // The recorder subscribes to the two topics a moment apart: their first samples may differ.
    let truth = summary["truth"].as_u64().unwrap();
    assert!(truth.abs_diff(raw) <= raw / 50, "{summary}");
    assert_eq!(summary["same_order"], true, "{summary}");
    let blinks = total(&summary, "invalid");
    assert!(blinks > 0, "blinks at 0.5 per second: {summary}");
    assert_eq!(count(&summary, "invalid", "invalid"), blinks, "{summary}");
    let fixation = total(&summary, "fixation");
    let found = count(&summary, "fixation", "fixation");
    // docs/benchmarks.md measures 95–97 % over runs; below 93 % is a change in the filter or
    // the script, not scheduling.
    assert!(
        found * 100 >= fixation * 93,
        "{found} of {fixation} fixation samples: {summary}"
    );
    // Pursuit (the tag followed while the vehicle turns) is what a velocity threshold cannot
    // label: reported, not judged.
    println!(
        "pursuit: {} samples, {} labelled fixation",
        total(&summary, "pursuit"),
        count(&summary, "pursuit", "fixation")
    );

    // The export's gaze target is the filter's: valid in fixations only.
    let run = only_dir(&dir.join("runs"));
    let npz = dir.join("gaze.npz");
    let export = Command::new(bin())
        .args([
            "export",
            run.to_str().unwrap(),
            "--out",
            npz.to_str().unwrap(),
        ])
        .args(["--gaze", "gaze_filter/gaze"])
        .output()
        .unwrap();
    assert!(export.status.success(), "{}", output_text(&export));
    let read = Command::new(python())
        .args(["-c", "import numpy, sys; v = numpy.load(sys.argv[1])['gaze_valid']; print(len(v), int(v.sum()))"])
        .arg(&npz)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&read.stdout).into_owned();
    let numbers: Vec<u64> = text
        .split_whitespace()
        .filter_map(|n| n.parse().ok())
        .collect();
    let [rows, valid] = numbers[..] else {
        panic!("{}", output_text(&read));
    };
    // A tick's gaze is valid when the latest sample was in a fixation: some of the time, not
    // always (saccades, pursuit, blinks).
    assert!(
        rows > 100 && valid > rows / 10 && valid < rows,
        "{rows} rows, {valid} valid"
    );
}

/// The one directory in `dir`.
fn only_dir(dir: &Path) -> std::path::PathBuf {
    let entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{dir:?}: {e}"))
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(entries.len(), 1, "{entries:?}");
    entries[0].clone()
}

/// The `gaze` operator alone into a recorder, from `source` (extra params `more`).
fn source_flow(name: &str, source: &str, more: &str) -> String {
    format!(
        r#"
name: {name}
operators:
  gaze:
    run: [{python}, {repo}/operators/gaze/gaze.py]
    outputs: {{ raw: Gaze }}
    params: {{ source: "{source}"{more} }}
  recorder:
    op: recorder
    inputs: {{ raw: gaze/raw }}
    params: {{ dir: runs }}
"#,
        python = python().display(),
        repo = repo().display(),
    )
}

/// A CSV trace plays to its end: every row a sample, in order, the invalid ones invalid; the end
/// is one line and exit 0. A file that is not there is one ERROR line naming it, and exit 1.
#[test]
fn a_csv_trace_plays_to_its_end_and_a_missing_one_is_one_error() {
    let dir = temp_dir("gaze-csv");
    let mut csv = String::from("t_s,x,y,valid\n");
    for i in 0..240 {
        let valid = !(100..130).contains(&i);
        csv.push_str(&format!(
            "{:.4},{},0.5,{}\n",
            f64::from(i) / 120.0,
            0.25 + f64::from(i % 2) * 0.001,
            u8::from(valid)
        ));
    }
    std::fs::write(dir.join("trace.csv"), csv).unwrap();
    let flow = write(
        &dir,
        "csv.yaml",
        &source_flow("gaze-csv", "file:trace.csv", ", pace: false"),
    );
    let (status, output) = run_until(&flow, "gaze");
    assert!(status.success(), "{output}");
    assert!(
        output.contains("end of file:trace.csv after 240 samples"),
        "{output}"
    );
    let out = Command::new(python())
        .arg(repo().join("tests/python/gaze_check.py"))
        .arg(dir.join("runs"))
        .args(["--raw", "gaze/raw"])
        .output()
        .unwrap();
    let summary: Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", output_text(&out)));
    assert_eq!(summary["raw"], 240, "{summary}");
    assert_eq!(summary["raw_valid"], 210, "{summary}");

    let missing = write(
        &dir,
        "missing.yaml",
        &source_flow("gaze-missing", "file:nope.csv", ""),
    );
    let (status, output) = run_until(&missing, "gaze");
    assert!(!status.success(), "{output}");
    let errors: Vec<&str> = output
        .lines()
        .filter(|l| l.contains("ERROR") && l.contains("gaze"))
        .collect();
    assert!(
        errors.iter().any(|l| l.contains("file:nope.csv")),
        "{output}"
    );
}

/// Pupil Core through Pupil Remote (tests/python/pupil_mock.py speaks its REQ and SUB protocol):
/// every datum a sample, its y flipped to the image's top-left origin.
#[test]
fn pupil_gaze_arrives_whole_and_upright() {
    let dir = temp_dir("gaze-pupil");
    let port = free_port();
    let flow = write(
        &dir,
        "pupil.yaml",
        &source_flow("gaze-pupil", &format!("pupil:127.0.0.1:{port}"), ""),
    );
    let truth = dir.join("truth.csv");
    let mut pupil = Collected::spawn(
        Command::new(python())
            .arg(repo().join("tests/python/pupil_mock.py"))
            .args(["--port", &port.to_string(), "--duration", "4"])
            .arg("--truth")
            .arg(&truth),
        "pupil",
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--timeout", "120"]);
    pupil.wait_for("sent 480 datums", Duration::from_secs(60));
    stop_cleanly(&mut up);
    let summary = check(
        &dir.join("runs"),
        "gaze/raw",
        "gaze_filter/none",
        ("--truth-csv", truth.to_str().unwrap()),
    );
    println!("{summary}");
    assert_eq!(summary["raw"], 480, "{summary}");
    assert_eq!(summary["validity_matches"], 480, "{summary}");
    assert_eq!(summary["y_flipped_right"], 480, "{summary}");
}

/// A peer on the filter's input key sending well-typed but absurd gaze — NaN and infinite
/// positions, 1e30, stamps at 0, at `u64::MAX`, going back, the same message replayed, a burst
/// of thousands — between plain samples: the filter never exits, labels every sample it took
/// (the recorder has one per sample it counted), and the plain fixation is still found.
#[test]
fn absurd_gaze_from_a_peer_never_takes_the_filter_down() {
    let dir = temp_dir("gaze-hostile");
    let flow = write(
        &dir,
        "hostile.yaml",
        "name: gaze-hostile
operators:
  tracker:
    run: [sleep, '600']
    outputs: { raw: Gaze }
  gaze_filter:
    op: gaze_filter
    inputs: { raw: tracker/raw }
  recorder:
    op: recorder
    inputs: { filtered: gaze_filter/gaze }
    params: { dir: runs }
",
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--timeout", "120"]);
    for operator in ["gaze_filter", "recorder"] {
        up.ready(operator, Duration::from_secs(60));
    }
    let peer = client(up.port);
    let publisher = peer
        .declare_publisher("hitl/gaze-hostile/tracker/raw")
        .wait()
        .unwrap();
    let gaze = |stamp_ns: u64, x: f32, y: f32, valid: bool, confidence: f32| Gaze {
        header: Header {
            stamp_ns,
            ..Header::default()
        },
        x,
        y,
        valid,
        confidence,
    };
    let start = u64::try_from(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos(),
    )
    .unwrap();
    let period = 8_333_333;
    let mut plain = Vec::new();
    let mut absurd = Vec::new();
    for i in 0..360u64 {
        let t = start + i * period;
        plain.push(gaze(t, 0.5, 0.5, true, 1.0));
        absurd.push(match i % 9 {
            0 => gaze(t + 1, f32::NAN, 0.5, true, 1.0),
            1 => gaze(t + 1, 0.5, f32::INFINITY, true, f32::NAN),
            2 => gaze(t + 1, 1e30, -1e30, true, 1e30),
            3 => gaze(0, 0.5, 0.5, true, 1.0),
            4 => gaze(u64::MAX, 0.5, 0.5, true, 1.0),
            5 => gaze(t.saturating_sub(10 * period), 0.5, 0.5, true, 1.0),
            6 => plain[plain.len() - 1].clone(), // a replay
            7 => gaze(t + 1, -0.0, 2.0, false, -1.0),
            _ => gaze(t + 1, f32::MIN_POSITIVE, f32::MAX, true, 0.0),
        });
    }
    let mut sent = 0u64;
    for (plain, absurd) in plain.iter().zip(&absurd) {
        for message in [plain, absurd] {
            publisher.put(encode(message).unwrap()).wait().unwrap();
            sent += 1;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    // A burst: thousands at once, stamped a nanosecond apart.
    for i in 0..5_000u64 {
        let message = gaze(start + 360 * period + i, 0.5, 0.5, true, 1.0);
        publisher.put(encode(&message).unwrap()).wait().unwrap();
        sent += 1;
    }
    stop_cleanly(&mut up);
    let output = up.output();
    assert!(
        !up.seen.iter().any(
            |e| matches!(e, FlowEvent::OperatorExited { operator, code, .. }
            if operator == "gaze_filter" && *code != Some(0))
        ),
        "{output}"
    );
    let labelled: u64 = output
        .lines()
        .find_map(|l| l.split("labelled ").nth(1)?.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no summary line: {output}"));
    eprintln!("sent {sent}, the filter labelled {labelled}");
    assert!(labelled >= 720 && labelled <= sent, "{output}");
    let summary = check(
        &dir.join("runs"),
        "gaze_filter/gaze",
        "gaze_filter/gaze",
        ("--truth-topic", "gaze_filter/gaze"),
    );
    assert_eq!(
        summary["raw"], labelled,
        "one recorded label per sample labelled: {summary}"
    );
    let fixation = count(&summary, "fixation", "fixation");
    assert!(
        fixation >= 300,
        "the plain fixation is still found: {summary}"
    );
}

/// LSL stays on this machine with `configs/lsl/loopback.cfg`: in a network namespace with a
/// real (veth) interface beside loopback, the whole LSL chain — outlet, `gaze`, recorder — sends
/// not one packet on the veth, while a resolver with liblsl's defaults does (the control: the
/// counter would have seen it).
#[test]
fn lsl_with_the_loopback_config_sends_nothing_beyond_loopback() {
    let Some(net) = hitl_flow_e2e::netns::Net::for_test(
        "lsl_with_the_loopback_config_sends_nothing_beyond_loopback",
    ) else {
        return;
    };
    let host = &net.gcs;
    let in_ns = |args: &[&str]| {
        let out = Command::new("ip")
            .args(["netns", "exec", &host.ns])
            .args(args)
            .output()
            .unwrap();
        assert!(out.status.success(), "{args:?}: {}", output_text(&out));
        String::from_utf8_lossy(&out.stdout).trim().to_owned()
    };
    // No IPv6 router solicitations on the veth: only what the processes send is counted.
    in_ns(&[
        "sysctl",
        "-qw",
        &format!("net.ipv6.conf.{}.disable_ipv6=1", host.link),
    ]);
    let tx = || -> u64 {
        in_ns(&[
            "cat",
            &format!("/sys/class/net/{}/statistics/tx_packets", host.link),
        ])
        .parse()
        .unwrap()
    };
    let python = python();
    let config = repo().join("configs/lsl/loopback.cfg");
    let config = config.to_str().unwrap();

    // The control: a resolver with liblsl's defaults multicasts on the veth.
    let before = tx();
    let resolve = "import pylsl; pylsl.resolve_byprop('type', 'Gaze', 1, 1.0)";
    let mut plain = host.start(&python, &["-c", resolve], &[("LSLAPICFG", "/nonexistent")]);
    assert!(plain.wait_exit(Duration::from_secs(30)).success());
    assert!(
        tx() > before,
        "the default resolver sent nothing on the veth: no control"
    );

    let dir = temp_dir("gaze-netns");
    let stream = format!("hitl-netns-{}", std::process::id());
    let flow = write(
        &dir,
        "flow.yaml",
        &source_flow(
            "gaze-netns",
            &format!("lsl:{stream}"),
            &format!(", lsl_config: {config}"),
        ),
    );
    let before = tx();
    let port = free_port().to_string();
    let mut up = host.start(
        &bin(),
        &[
            "up",
            flow.to_str().unwrap(),
            "--timeout",
            "60",
            "--events",
            "json",
        ],
        &[("HITL_ROUTER_PORT", port.as_str())],
    );
    up.wait_for(
        r#"{"event":"operator_ready","operator":"recorder"}"#,
        Duration::from_secs(60),
    );
    let truth = dir.join("truth.csv");
    let outlet_py = repo().join("tests/python/lsl_gaze_outlet.py");
    let mut outlet = host.start(
        &python,
        &[
            outlet_py.to_str().unwrap(),
            "--name",
            &stream,
            "--duration",
            "2",
            "--truth",
            truth.to_str().unwrap(),
        ],
        &[("LSLAPICFG", config)],
    );
    outlet.wait_for("pushed 240 samples", Duration::from_secs(60));
    up.signal(libc::SIGINT);
    assert!(up.wait_exit(Duration::from_secs(60)).success());
    assert_eq!(tx(), before, "LSL or the flow sent packets beyond loopback");
    let summary = check(
        &dir.join("runs"),
        "gaze/raw",
        "gaze_filter/none",
        ("--truth-csv", truth.to_str().unwrap()),
    );
    assert_eq!(summary["raw"], 240, "{summary}");
}

/// `check: true`: `hitl-flow check` and `up` ask the gaze source about its params before anything
/// starts — a window off the screen, a file that is not there — and report its refusal as DF007
/// at the param (here the command line that set it); `up` starts nothing.
#[test]
fn the_gaze_sources_own_check_runs_in_check_and_up() {
    let flow = repo().join("dataflows/sim-teleop-gaze.yaml");
    let flow = flow.to_str().unwrap();
    let run = |args: &[&str]| {
        let out = Command::new(bin()).args(args).output().unwrap();
        (out.status.success(), output_text(&out))
    };
    let (ok, output) = run(&["check", flow]);
    assert!(ok, "{output}");
    let (ok, output) = run(&[
        "check",
        flow,
        "--set",
        "gaze.window={x: 0, y: 0, width: 5000, height: 10}",
    ]);
    assert!(!ok, "{output}");
    assert!(
        output.contains("error[DF007]: operator 'gaze' refused its params: param 'window'"),
        "{output}"
    );
    assert!(
        output.contains("--> --set gaze.window (command line)"),
        "{output}"
    );
    let (ok, output) = run(&["check", flow, "--set", "gaze.source=file:nope.csv"]);
    assert!(!ok, "{output}");
    assert!(
        output.contains("param 'source': nope.csv: no such file"),
        "{output}"
    );
    let (ok, output) = run(&[
        "up",
        flow,
        "--set",
        "gaze.source=file:nope.csv",
        "--timeout",
        "5",
    ]);
    assert!(!ok, "{output}");
    assert!(output.contains("refused its params"), "{output}");
    assert!(
        !output.contains("started '"),
        "up started operators: {output}"
    );
}
