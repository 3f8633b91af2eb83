//! A recording survives a power cut. The recorder writes to an ext4 file system on a loop device;
//! mid-recording the test copies the loop device's backing file — what the disk holds at that
//! instant, without what is still only in the page cache: exactly what a power cut leaves — and
//! mounts the copy (its journal replayed, as after a reboot). Every message of every chunk the
//! recorder had flushed before the cut is in the copy's file, read by the `mcap` crate (not
//! hitl_recording). A file the test writes just before the cut without fsync is not (the control:
//! the copy really loses what was not synced). Needs root (`losetup`, `mount`); skipped with a
//! line saying so where that is not permitted.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    path::{Path, PathBuf},
    process::Command,
    time::{Duration, Instant},
};

use hitl_flow_e2e::*;

/// An ext4 image mounted through a loop device, unmounted (and its loop device freed) when dropped.
struct Mounted(PathBuf);

impl Mounted {
    fn new(image: &Path, at: &Path, make: bool) -> Result<Mounted, String> {
        std::fs::create_dir_all(at).unwrap();
        if make {
            run(Command::new("truncate").args(["-s", "64M"]).arg(image))?;
            run(Command::new("mkfs.ext4").arg("-q").arg(image))?;
        }
        run(Command::new("mount")
            .args(["-o", "loop"])
            .arg(image)
            .arg(at))?;
        Ok(Mounted(at.to_path_buf()))
    }
}

impl Drop for Mounted {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

fn run(command: &mut Command) -> Result<(), String> {
    let out = command.output().map_err(|e| format!("{command:?}: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!("{command:?}: {}", output_text(&out)))
    }
}

/// The messages (log time, sequence, bytes) a stream reader gets from `file` before any damage.
fn readable(file: &Path) -> Vec<(u64, u32, Vec<u8>)> {
    let Ok(bytes) = std::fs::read(file) else {
        return Vec::new();
    };
    match mcap::MessageStream::new(&bytes) {
        Ok(stream) => stream
            .map_while(Result::ok)
            .map(|m| (m.log_time, m.sequence, m.data.to_vec()))
            .collect(),
        Err(_) => Vec::new(),
    }
}

/// Polls `file` until a stream reader gets more than `than` messages from it.
fn grown(file: &Path, than: usize, timeout: Duration) -> Vec<(u64, u32, Vec<u8>)> {
    let deadline = Instant::now() + timeout;
    loop {
        let messages = readable(file);
        if messages.len() > than {
            return messages;
        }
        assert!(
            Instant::now() < deadline,
            "{} did not grow past {than}",
            file.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn everything_flushed_before_a_power_cut_is_on_the_disk() {
    let dir = temp_dir("power-cut");
    let disk = dir.join("disk");
    let image = dir.join("disk.img");
    let live = match Mounted::new(&image, &disk, true) {
        Ok(mounted) => mounted,
        Err(why) => {
            eprintln!("SKIPPED: cannot mount an ext4 loop device here (needs root): {why}");
            return;
        }
    };
    let flow = write(
        &dir,
        "flow.yaml",
        &format!(
            r#"
name: power-cut
operators:
  ticker: {{ op: ticker, params: {{ rate_hz: 500, payload_bytes: 512 }} }}
  recorder:
    op: recorder
    inputs: {{ all: "**" }}
    params: {{ dir: {disk}, flush_every_s: 0.2 }}
"#,
            disk = disk.display()
        ),
    );
    let mut up = Running::start(&["up", flow.to_str().unwrap(), "--timeout", "120"]);
    let deadline = Instant::now() + Duration::from_secs(60);
    let file = loop {
        let run = std::fs::read_dir(&disk)
            .unwrap()
            .filter_map(Result::ok)
            .map(|e| e.path())
            .find(|p| p.is_dir() && p.file_name().is_some_and(|n| n != "lost+found"));
        if let Some(file) = run
            .map(|r| r.join("between-0000.mcap"))
            .filter(|f| f.exists())
        {
            break file;
        }
        assert!(Instant::now() < deadline, "no recording: {}", up.output());
        std::thread::sleep(Duration::from_millis(50));
    };
    // A few flushes in; then one more chunk: the writer fsyncs each flush before it writes the
    // next chunk, so once a further chunk shows, everything read before it is synced.
    let synced = grown(&file, 100, Duration::from_secs(60));
    grown(&file, synced.len(), Duration::from_secs(10));
    // The control: written, never synced.
    let unsynced = disk.join("unsynced.bin");
    std::fs::write(&unsynced, vec![0xab_u8; 1 << 20]).unwrap();
    // The power cut: the disk's contents at this instant.
    let cut = dir.join("cut.img");
    std::fs::copy(&image, &cut).unwrap();

    up.signal(libc::SIGINT);
    let status = up.wait_exit(Duration::from_secs(60));
    assert!(status.success(), "{}", up.output());
    drop(live);

    let after = dir.join("after");
    let _copy = Mounted::new(&cut, &after, false).unwrap();
    let relative = file.strip_prefix(&disk).unwrap();
    let survived = readable(&after.join(relative));
    assert!(
        survived.len() >= synced.len() && survived[..synced.len()] == synced[..],
        "{} of the {} messages flushed before the cut survived it",
        survived.len().min(synced.len()),
        synced.len()
    );
    let control = std::fs::read(after.join("unsynced.bin")).unwrap_or_default();
    assert!(
        control.len() < 1 << 20 || control.iter().any(|b| *b != 0xab),
        "the unsynced control file survived whole: the copy is no power cut"
    );
    eprintln!(
        "flushed before the cut: {} messages; in the copy: {}; the unsynced control kept {} of {} bytes",
        synced.len(),
        survived.len(),
        control.iter().filter(|b| **b == 0xab).count(),
        1 << 20
    );
}
