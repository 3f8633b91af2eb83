//! `hitl-flow export` and `hitl-flow recover` end to end, on real recordings: the scripted human
//! flies demonstrations with the recorder on, the export is read back with NumPy and checked row
//! by row against the MCAP files as the Python `mcap` package reads them
//! (tests/python/export_check.py); a recorder SIGKILLed mid-episode leaves a file `recover`
//! restores to its last complete chunk, while the control loop goes on ticking; and bad input
//! is a clear error.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    path::{Path, PathBuf},
    process::{Command, Output},
    sync::mpsc,
    time::{Duration, Instant},
};

use hitl_flow_e2e::{
    events::{FlowEvent, UpEvents},
    *,
};
use zenoh::Wait;

/// Demonstrations by the expert with the shipped policy running beside it (so there are
/// PolicyActions), recorded into `rec/` beside the flow file; `recorder` is the recorder's
/// extra YAML (its `restart:`, or other inputs).
fn flight(name: &str, recorder_inputs: &str, recorder_extra: &str) -> String {
    let more = format!(
        r#"  policy:
    op: policy
    inputs: {{ features: apriltag/features }}
    params: {{ model: {model} }}
  recorder:
    op: recorder
    inputs: {recorder_inputs}
    params: {{ dir: rec }}
{recorder_extra}"#,
        model = repo().join("policies/goto-tag.onnx").display()
    );
    expert_flight(name, "spawn_set: eval, seed: 5", &more)
}

const ALL: &str = r#"{ all: "**" }"#;

fn hitl(args: &[&str]) -> Output {
    let output = Command::new(bin()).args(args).output().unwrap();
    let text = output_text(&output);
    assert!(!text.contains("panicked"), "{args:?} panicked:\n{text}");
    output
}

/// Runs hitl-flow, asserts success; its stdout and stderr.
fn ok(args: &[&str]) -> (String, String) {
    let output = hitl(args);
    assert!(
        output.status.success(),
        "{args:?}:\n{}",
        output_text(&output)
    );
    (
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// Runs hitl-flow, asserts a non-zero exit with an error line containing `needle`.
fn refused(args: &[&str], needle: &str) {
    let output = hitl(args);
    let text = output_text(&output);
    assert!(!output.status.success(), "{args:?} succeeded:\n{text}");
    assert!(
        text.contains("error: ") && text.contains(needle),
        "{args:?}: no error about {needle:?}:\n{text}"
    );
    eprintln!("{args:?} →\n{text}");
}

/// export_check.py's JSON line.
fn python_check(args: &[&Path]) -> serde_json::Value {
    let output = Command::new(python())
        .arg(repo().join("tests/python/export_check.py"))
        .args(args)
        .output()
        .unwrap();
    let text = output_text(&output);
    assert!(output.status.success(), "export_check failed:\n{text}");
    serde_json::from_str(String::from_utf8_lossy(&output.stdout).trim()).unwrap()
}

fn check_export(npz: &Path, runs: &[&Path]) -> serde_json::Value {
    let mut args: Vec<&Path> = vec![Path::new("export"), npz];
    args.extend(runs);
    python_check(&args)
}

/// The number before `word` in `text` ("577 rows" → 577).
fn number_before(text: &str, word: &str) -> u64 {
    let at = text
        .find(&format!(" {word}"))
        .unwrap_or_else(|| panic!("no '{word}' in: {text}"));
    text[..at]
        .rsplit([' ', '(', '—'])
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no number before '{word}' in: {text}"))
}

/// The run directories under `dir/rec`, oldest first.
fn runs_in(dir: &Path) -> Vec<PathBuf> {
    let mut runs: Vec<PathBuf> = std::fs::read_dir(dir.join("rec"))
        .map(|entries| entries.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    runs.sort();
    runs
}

fn fly(dir: &Path, name: &str, flow: &str, episodes: u64) -> PathBuf {
    let file = write(dir, "flow.yaml", flow);
    let episodes = episodes.to_string();
    let mut up = Running::start(&["up", file.to_str().unwrap(), "--episodes", &episodes]);
    let status = up.wait_exit(Duration::from_secs(240));
    assert!(status.success(), "{name}:\n{}", up.output());
    let runs = runs_in(dir);
    assert_eq!(runs.len(), 1, "{runs:?}");
    runs[0].clone()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        std::fs::copy(&path, to.join(path.file_name().unwrap())).unwrap();
    }
}

#[test]
fn an_export_holds_every_episode_tick_as_the_mcap_files_say_also_of_a_cut_short_file() {
    let dir = temp_dir("export");
    let run = fly(&dir, "export", &flight("export", ALL, ""), 2);
    let npz = dir.join("demos.npz");
    let (summary, _) = ok(&[
        "export",
        run.to_str().unwrap(),
        "--out",
        npz.to_str().unwrap(),
    ]);
    let rows = number_before(&summary, "rows");
    let human = number_before(&summary, "human)");
    eprintln!("{summary}");
    let checked = check_export(&npz, &[&run]);
    assert_eq!(checked["rows"], rows, "{summary}");
    assert_eq!(checked["human_rows"], human, "{summary}");
    // Demonstrations: the human flies (nearly) every tick.
    assert!(rows > 100 && human * 10 > rows * 9, "{summary}");
    assert!(!npz.with_extension("npz.partial").exists());
    refused(
        &[
            "export",
            run.to_str().unwrap(),
            "--out",
            npz.to_str().unwrap(),
            "--observation",
            "nope/features",
        ],
        "--observation nope/features: no Features topic /nope/features",
    );

    // A file cut in the middle of a chunk: the export warns, names `recover`, and goes on.
    let cut_run = dir.join("cut").join(run.file_name().unwrap());
    copy_dir(&run, &cut_run);
    let episode = largest_episode_file(&cut_run);
    let full_len = std::fs::metadata(&episode).unwrap().len();
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(&episode)
        .unwrap();
    file.set_len(full_len * 3 / 5).unwrap();
    drop(file);
    let cut_npz = dir.join("cut.npz");
    let (cut_summary, warnings) = ok(&[
        "export",
        cut_run.to_str().unwrap(),
        "--out",
        cut_npz.to_str().unwrap(),
    ]);
    let episode_name = episode.to_str().unwrap();
    assert!(
        warnings.contains(&format!("{episode_name}: cut short"))
            && warnings.contains(&format!("hitl-flow recover {episode_name}")),
        "{warnings}"
    );
    assert!(cut_summary.contains("1 file(s) cut short"), "{cut_summary}");
    let cut_rows = number_before(&cut_summary, "rows");
    assert!(cut_rows < rows, "{cut_summary} vs {summary}");
    assert_eq!(check_export(&cut_npz, &[&cut_run])["rows"], cut_rows);

    // `recover` keeps exactly what a stream reader reads of it, into a file with a summary.
    let (recovered_line, _) = ok(&["recover", episode_name]);
    let recovered = episode.with_file_name(format!(
        "{}.recovered.mcap",
        episode.file_stem().unwrap().to_str().unwrap()
    ));
    let damaged = python_check(&[Path::new("damaged"), &episode, &recovered]);
    eprintln!("{recovered_line}{damaged}");
    assert_eq!(
        number_before(&recovered_line, "messages kept"),
        damaged["messages"]
    );
    assert_eq!(number_before(&recovered_line, "chunks"), damaged["chunks"]);
    assert_eq!(
        number_before(&recovered_line, "bytes unreadable"),
        damaged["unreadable"]
    );
    assert!(damaged["messages"].as_u64().unwrap() > 0, "{damaged}");
    assert!(damaged["attachments"].as_u64().unwrap() > 0, "{damaged}");

    // A whole file is left alone: nothing written.
    let (whole, _) = ok(&["recover", recovered.to_str().unwrap()]);
    assert!(whole.contains("is whole"), "{whole}");
    assert!(!recovered
        .with_file_name(format!(
            "{}.recovered.mcap",
            recovered.file_stem().unwrap().to_str().unwrap()
        ))
        .exists());

    // Repaired in place, the run exports without a warning, the same rows as read cut short.
    ok(&["recover", episode_name, "--in-place"]);
    std::fs::remove_file(&recovered).unwrap();
    let (repaired, warnings) = ok(&[
        "export",
        cut_run.to_str().unwrap(),
        "--out",
        cut_npz.to_str().unwrap(),
    ]);
    assert!(!warnings.contains("cut short"), "{warnings}");
    assert_eq!(number_before(&repaired, "rows"), cut_rows, "{repaired}");
}

fn largest_episode_file(run: &Path) -> PathBuf {
    std::fs::read_dir(run)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("episode-"))
        })
        .max_by_key(|p| std::fs::metadata(p).unwrap().len())
        .unwrap()
}

/// The episode file the recorder is writing: the newest, grown for 3 s (two chunks or more) and
/// its episode not ended by the task — a short episode can end while its file is watched, and
/// its closed file would be whole, nothing to recover.
fn open_episode(up: &mut UpEvents, run: &Path, timeout: Duration) -> String {
    let deadline = Instant::now() + timeout;
    let mut watched: Option<(String, Instant, u64)> = None;
    loop {
        assert!(
            Instant::now() < deadline,
            "no episode file grew for 3 s in {run:?}"
        );
        std::thread::sleep(Duration::from_millis(50)); // polling a file, not timing the flow
        let newest = std::fs::read_dir(run)
            .unwrap()
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter(|n| n.starts_with("episode-"))
            .max();
        let Some(newest) = newest else { continue };
        let size = std::fs::metadata(run.join(&newest)).map_or(0, |m| m.len());
        match &mut watched {
            Some((name, _, seen)) if *name == newest => *seen = (*seen).max(size),
            _ => watched = Some((newest.clone(), Instant::now(), size)),
        }
        let Some((name, since, _)) = &watched else {
            continue;
        };
        let id: Option<u64> = name
            .trim_start_matches("episode-")
            .get(..6)
            .and_then(|digits| digits.parse().ok());
        up.lines(); // the events so far
        let ended = up
            .seen
            .iter()
            .any(|e| matches!(e, FlowEvent::EpisodeEnded { episode, .. } if Some(*episode) == id));
        if ended {
            // Wait for the next episode's file.
            watched = None;
            continue;
        }
        if since.elapsed() > Duration::from_secs(3) {
            return name.clone();
        }
    }
}

/// The arbiter's ticks as a test-side subscriber receives them: (when received, stamp).
fn watch_ticks(session: &zenoh::Session, flow: &str) -> mpsc::Receiver<(Instant, u64)> {
    #[allow(
        clippy::disallowed_methods,
        reason = "a test's collector: 50 Hz for seconds"
    )]
    let (tx, rx) = mpsc::channel();
    session
        .declare_subscriber(format!("hitl/{flow}/arbiter/tick"))
        .callback(move |sample| {
            let tick: hitl_schemas::ControlTick =
                hitl_schemas::decode(&sample.payload().to_bytes()).unwrap();
            let _ = tx.send((Instant::now(), tick.header.stamp_ns));
        })
        .background()
        .wait()
        .unwrap();
    rx
}

#[test]
fn a_recorder_killed_mid_episode_is_recovered_to_its_last_chunk_and_the_control_loop_never_stalls()
{
    const FLOW: &str = "export-killed";
    let dir = temp_dir("export-killed");
    let restart = "    restart: { policy: on-failure, max_restarts: 1, backoff_ms: 200 }\n";
    let file = write(&dir, "flow.yaml", &flight(FLOW, ALL, restart));
    let mut up = UpEvents::start(&["up", file.to_str().unwrap(), "--timeout", "120"]);
    let recorder = up.started("recorder", Duration::from_secs(30));
    up.ready("arbiter", Duration::from_secs(30));
    let session = client(up.port);
    let ticks = watch_ticks(&session, FLOW);
    // The recorder's own line: its run directory exists (no event says so).
    up.wait_line("recording ", Duration::from_secs(30));
    let first_run = runs_in(&dir).into_iter().next().unwrap();
    let episode = open_episode(&mut up, &first_run, Duration::from_secs(90));

    send_signal(recorder, libc::SIGKILL);
    let killed = Instant::now();
    wait_all_gone(&[recorder], Duration::from_secs(10));
    up.wait(
        "the recorder's exit, restarting",
        Duration::from_secs(10),
        |e| matches!(e, FlowEvent::OperatorExited { operator, restarting: true, .. } if operator == "recorder"),
    );
    // The restarted recorder makes a run directory of its own.
    let deadline = Instant::now() + Duration::from_secs(30);
    while runs_in(&dir).len() < 2 {
        assert!(Instant::now() < deadline, "the recorder did not come back");
        std::thread::sleep(Duration::from_millis(50)); // polling a directory, not timing the flow
    }

    // The ticks from a second before the kill to three after: no gap in their stamps.
    let mut stamps = Vec::new();
    let window_start = killed - Duration::from_secs(1);
    loop {
        let (at, stamp) = ticks.recv_timeout(Duration::from_secs(2)).unwrap();
        if at >= window_start {
            stamps.push(stamp);
        }
        if at > killed + Duration::from_secs(3) {
            break;
        }
    }
    let gaps: Vec<u64> = stamps
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]))
        .collect();
    let worst = gaps.iter().copied().max().unwrap_or(u64::MAX);
    eprintln!(
        "{} ticks around the kill, largest stamp gap {:.1} ms",
        stamps.len(),
        worst as f64 / 1e6
    );
    assert!(stamps.len() > 150, "{} ticks in 4 s", stamps.len());
    // The bound is the arbiter's shortest staleness timeout (human and policy, 250 ms): a
    // consumer's death that held the loop (a publisher blocked on its link) would hold it for
    // up to Zenoh's 5 s. Scheduling alone reaches 120 ms on two busy cores in a debug build,
    // with or without a kill (measured: two busy loops beside this test; docs/recording.md).
    assert!(
        worst <= 250_000_000,
        "the control loop stalled: a {worst} ns gap"
    );
    up.signal(libc::SIGINT);
    up.wait_exit(Duration::from_secs(60));

    // recover keeps every complete chunk: exactly what the Python stream reader reads of it.
    let killed_file = first_run.join(&episode);
    let out = dir.join("recovered.mcap");
    let (line, _) = ok(&[
        "recover",
        killed_file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let damaged = python_check(&[Path::new("damaged"), &killed_file, &out]);
    eprintln!("{line}{damaged}");
    assert_eq!(number_before(&line, "messages kept"), damaged["messages"]);
    assert_eq!(number_before(&line, "chunks"), damaged["chunks"]);
    assert_eq!(
        number_before(&line, "bytes unreadable"),
        damaged["unreadable"]
    );
    assert!(damaged["chunks"].as_u64().unwrap() >= 2, "{damaged}");

    // Both runs export together (one flow), the killed file read up to its damage.
    let runs = runs_in(&dir);
    let npz = dir.join("both.npz");
    let mut args = vec!["export"];
    args.extend(runs.iter().map(|r| r.to_str().unwrap()));
    args.extend(["--out", npz.to_str().unwrap()]);
    let (summary, warnings) = ok(&args);
    assert!(warnings.contains("cut short"), "{warnings}");
    let run_refs: Vec<&Path> = runs.iter().map(PathBuf::as_path).collect();
    assert_eq!(
        check_export(&npz, &run_refs)["rows"],
        number_before(&summary, "rows")
    );
}

#[test]
fn bad_input_is_a_clear_error_never_a_panic() {
    let dir = temp_dir("export-bad");
    // Episodes recorded without the arbiter's ticks.
    let no_tick_dir = dir.join("no-tick");
    std::fs::create_dir_all(&no_tick_dir).unwrap();
    let inputs = "{ episode: arbiter/episode, features: apriltag/features, human: expert/human }";
    let no_tick = fly(
        &no_tick_dir,
        "no-tick",
        &flight("export-no-tick", inputs, ""),
        1,
    );
    // A run of another flow, without episodes.
    let ticker_dir = dir.join("ticker");
    std::fs::create_dir_all(&ticker_dir).unwrap();
    let ticker_flow = write(
        &ticker_dir,
        "flow.yaml",
        r#"
name: export-ticker
operators:
  ticker: { op: ticker, params: { rate_hz: 100, count: 50 } }
  recorder: { op: recorder, inputs: { all: "**" }, params: { dir: rec } }
"#,
    );
    let (status, output) = run_until(&ticker_flow, "ticker");
    assert!(status.success(), "{output}");
    let ticker = runs_in(&ticker_dir).into_iter().next().unwrap();
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = dir.join("out.npz");
    let out = out.to_str().unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_owned();

    refused(
        &["export", &s(&dir.join("nowhere")), "--out", out],
        "cannot read",
    );
    refused(&["export", &s(&empty), "--out", out], "no manifest.json");
    refused(&["export", &s(&no_tick), "--out", out], "no ControlTick");
    refused(
        &["export", &s(&no_tick), &s(&ticker), "--out", out],
        "a training set comes from one flow",
    );
    refused(&["export", &s(&ticker), "--out", out], "no episode files");
    assert!(!Path::new(out).exists());

    let not_mcap = no_tick.join("manifest.json");
    refused(&["recover", &s(&not_mcap)], "not an MCAP file");
    refused(&["recover", &s(&dir.join("nowhere.mcap"))], "cannot read");
    refused(
        &["recover", &s(&not_mcap), &s(&not_mcap), "--out", out],
        "--out names one output file",
    );
}
