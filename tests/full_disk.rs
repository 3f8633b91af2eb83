//! A full disk mid-flight stops the experiment: the recording's directory is a small tmpfs that
//! the test fills up while episode 1 flies. The recorder fails for good (exit code 78, not
//! restarted although its policy is `on-failure`), `up` stops the flow (exit 3), no further
//! episode takes off, one line names the path and what to do — and nothing that was on the disk
//! before the fill is lost: every file read back by the `mcap` crate (not hitl_recording) holds
//! at least what it held just before. Needs root (`mount -t tmpfs`); skipped with a line saying
//! so where mounting is not permitted. An unwritable directory (a read-only mount) stops the
//! flow the same way before anything flies.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    collections::BTreeMap,
    io::Write,
    path::{Path, PathBuf},
    process::Command,
    time::{Duration, Instant},
};

use hitl_flow_e2e::{events::FlowEvent, events::UpEvents, *};

/// A tmpfs mounted for the test, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    /// `options`: `size=8m`, `ro,size=1m`.
    fn mount(dir: &Path, options: &str) -> Result<Tmpfs, String> {
        std::fs::create_dir_all(dir).unwrap();
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(dir)
            .output()
            .map_err(|e| e.to_string())?;
        if out.status.success() {
            Ok(Tmpfs(dir.to_path_buf()))
        } else {
            Err(output_text(&out))
        }
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// Every `.mcap` under `run` → its messages (log time, sequence, bytes) as far as a stream
/// reader gets before the damage.
fn readable(run: &Path) -> BTreeMap<String, Vec<(u64, u32, Vec<u8>)>> {
    let mut files = BTreeMap::new();
    for entry in std::fs::read_dir(run).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "mcap") {
            let bytes = std::fs::read(&path).unwrap();
            let messages = match mcap::MessageStream::new(&bytes) {
                Ok(stream) => stream
                    .map_while(Result::ok)
                    .map(|m| (m.log_time, m.sequence, m.data.to_vec()))
                    .collect(),
                Err(_) => Vec::new(), // not even its magic on disk yet
            };
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            files.insert(name, messages);
        }
    }
    files
}

#[test]
fn a_full_disk_stops_the_flow_with_one_line_and_loses_nothing_written() {
    let dir = temp_dir("full-disk");
    let disk = dir.join("disk");
    let _tmpfs = match Tmpfs::mount(&disk, "size=8m") {
        Ok(tmpfs) => tmpfs,
        Err(why) => {
            eprintln!("SKIPPED: cannot mount a tmpfs here (needs root): {why}");
            return;
        }
    };
    let flow = write(
        &dir,
        "flow.yaml",
        &expert_flight(
            "full-disk",
            "seed: 3",
            &format!(
                r#"  recorder:
    op: recorder
    inputs: {{ all: "**" }}
    restart: on-failure
    params: {{ dir: {disk}, flush_every_s: 0.2 }}
"#,
                disk = disk.display()
            ),
        )
        .replace(
            "task: task/status }",
            "task: task/status, saved: recorder/saved }",
        ),
    );
    assert!(flow_text(&flow).contains("saved: recorder/saved"));
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--timeout", "150"]);
    up.wait("episode 1 started", Duration::from_secs(120), |e| {
        matches!(e, FlowEvent::EpisodeStarted { episode: 1, .. })
    });
    let run = std::fs::read_dir(&disk)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    // Something flushed before the fill, so that "nothing lost" is not said of nothing.
    let deadline = Instant::now() + Duration::from_secs(30);
    let before = loop {
        let files = readable(&run);
        if files.values().any(|m| !m.is_empty()) {
            break files;
        }
        assert!(Instant::now() < deadline, "nothing flushed: {files:?}");
        std::thread::sleep(Duration::from_millis(50));
    };

    // Fill the disk: the recorder's next flush finds no space.
    let mut filler = std::fs::File::create(disk.join("filler")).unwrap();
    let block = vec![0u8; 64 << 10];
    while filler
        .write_all(&block)
        .and_then(|()| filler.sync_data())
        .is_ok()
    {}

    let status = up.wait_exit(Duration::from_secs(90));
    let output = up.output();
    assert_eq!(status.code(), Some(3), "{output}");
    let seen = up.seen.clone();
    let exit = seen
        .iter()
        .position(
            |e| matches!(e, FlowEvent::OperatorExited { operator, .. } if operator == "recorder"),
        )
        .unwrap_or_else(|| panic!("the recorder never exited: {seen:#?}"));
    assert!(
        matches!(
            &seen[exit],
            FlowEvent::OperatorExited {
                code: Some(78),
                restarting: false,
                ..
            }
        ),
        "{:?}",
        seen[exit]
    );
    let recorder_starts = seen
        .iter()
        .filter(
            |e| matches!(e, FlowEvent::OperatorStarted { operator, .. } if operator == "recorder"),
        )
        .count();
    assert_eq!(recorder_starts, 1, "a failure for good is not restarted");
    let late_starts: Vec<_> = seen[exit..]
        .iter()
        .filter(|e| matches!(e, FlowEvent::EpisodeStarted { .. }))
        .collect();
    assert!(
        late_starts.is_empty(),
        "took off after the recorder failed: {late_starts:?}"
    );
    // The fill came while episode 1 flew: it was the only one.
    let starts = seen
        .iter()
        .filter(|e| matches!(e, FlowEvent::EpisodeStarted { .. }))
        .count();
    assert_eq!(starts, 1, "{seen:#?}");
    assert!(
        seen.iter().any(|e| matches!(e, FlowEvent::FlowStopped { clean: false, reason } if reason.contains("recorder"))),
        "{seen:#?}"
    );
    // One line says what happened, where, and what to do.
    one_line_naming(
        up.lines(),
        &output,
        "recording stopped: cannot write",
        &disk,
        "No space left on device",
    );

    // Nothing that was on the disk before the fill is gone.
    let after = readable(&run);
    for (file, messages) in &before {
        let now = after.get(file).unwrap_or_else(|| panic!("{file} is gone"));
        assert!(
            now.len() >= messages.len() && now[..messages.len()] == messages[..],
            "{file}: {} messages readable before the fill, {} after",
            messages.len(),
            now.len()
        );
    }
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("manifest.json")).unwrap())
            .expect("the manifest is whole");
    assert_eq!(manifest["flow"], "full-disk");
    eprintln!(
        "before the fill: {:?}; after: {:?}",
        before.iter().map(|(f, m)| (f, m.len())).collect::<Vec<_>>(),
        after.iter().map(|(f, m)| (f, m.len())).collect::<Vec<_>>()
    );
}

#[test]
fn an_unwritable_recording_dir_stops_the_flow_before_it_flies() {
    let dir = temp_dir("read-only");
    let disk = dir.join("ro");
    let _tmpfs = match Tmpfs::mount(&disk, "ro,size=1m") {
        Ok(tmpfs) => tmpfs,
        Err(why) => {
            eprintln!("SKIPPED: cannot mount a tmpfs here (needs root): {why}");
            return;
        }
    };
    let flow = write(
        &dir,
        "flow.yaml",
        &format!(
            r#"
name: read-only
operators:
  ticker: {{ op: ticker, params: {{ rate_hz: 50 }} }}
  recorder:
    op: recorder
    inputs: {{ all: "**" }}
    restart: on-failure
    params: {{ dir: {disk} }}
"#,
            disk = disk.display()
        ),
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--timeout", "60"]);
    let status = up.wait_exit(Duration::from_secs(60));
    let output = up.output();
    assert_eq!(status.code(), Some(3), "{output}");
    let exits: Vec<_> = up
        .seen
        .iter()
        .filter(
            |e| matches!(e, FlowEvent::OperatorExited { operator, .. } if operator == "recorder"),
        )
        .collect();
    assert!(
        matches!(
            exits.as_slice(),
            [FlowEvent::OperatorExited {
                code: Some(78),
                restarting: false,
                ..
            }]
        ),
        "{exits:?}"
    );
    one_line_naming(
        up.lines(),
        &output,
        "cannot create the run directory under",
        &disk,
        "Read-only file system",
    );
}

/// Exactly one of `lines` says `what`, and it names the disk, the system's reason and the fix.
fn one_line_naming(lines: &[String], output: &str, what: &str, disk: &Path, reason: &str) {
    let said: Vec<&String> = lines.iter().filter(|l| l.contains(what)).collect();
    assert_eq!(said.len(), 1, "{output}");
    let line = said[0];
    assert!(line.contains(&disk.display().to_string()), "{line}");
    assert!(line.contains(reason), "{line}");
    assert!(line.contains("another `dir`"), "{line}");
}

fn flow_text(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap()
}
