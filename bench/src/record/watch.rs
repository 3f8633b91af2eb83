//! What a process costs while it records, from outside it: CPU time from `/proc/<pid>/stat`
//! (utime + stime, all threads, those that ended included), of its main thread and of the
//! rest from `/proc/<pid>/task/*/stat`, and the bytes its recording directory holds. Also the machine's load average and, as the disk's
//! anchor, how fast a plain sequential write goes on the same disk.

use std::{
    io::Write,
    path::{Path, PathBuf},
    process::Command,
    time::Instant,
};

use anyhow::Context;
use hitl_sdk::now_ns;
use serde::Serialize;

/// The recorder's thread that encodes, compresses and writes (operators/recorder/src/writer.rs).
/// zstd's compression workers, which the mcap crate starts for each file from that thread,
/// inherit its name and end with the file.
pub const WRITER_THREAD: &str = "recorder-writer";

/// One look at the process.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub at_ns: u64,
    /// CPU seconds so far: the whole process; its writer thread with zstd's workers (the whole
    /// less the threads not of the writer, which live as long as the process: the workers
    /// come and go, and what ended counts only in the whole); its main thread (the recorder's
    /// loop: taking messages from the SDK, the ledger, queueing for the writer).
    pub cpu_s: f64,
    pub writer_s: f64,
    pub main_s: f64,
    /// Bytes under the recording directory.
    pub bytes: u64,
}

/// Samples of one process, taken while it lives.
#[derive(Debug)]
pub struct Watch {
    pid: u32,
    dir: PathBuf,
    tick_s: f64,
    pub samples: Vec<Sample>,
}

/// CPU and write rates between two samples.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Usage {
    pub seconds: f64,
    /// Percent of one core.
    pub cpu_pct: f64,
    pub writer_pct: f64,
    pub main_pct: f64,
    pub bytes_per_s: f64,
}

impl Watch {
    pub fn new(pid: u32, dir: &Path) -> Watch {
        Watch {
            pid,
            dir: dir.to_owned(),
            tick_s: 1.0 / clock_ticks_per_s(),
            samples: Vec::new(),
        }
    }

    /// Takes a sample; false once the process is gone.
    pub fn poll(&mut self) -> bool {
        let Some(ticks) = stat_ticks(&format!("/proc/{}/stat", self.pid)) else {
            return false;
        };
        let others = thread_ticks(self.pid, |name| name != WRITER_THREAD).unwrap_or(0);
        let main = stat_ticks(&format!("/proc/{0}/task/{0}/stat", self.pid)).unwrap_or(0);
        self.samples.push(Sample {
            at_ns: now_ns(),
            cpu_s: ticks as f64 * self.tick_s,
            writer_s: ticks.saturating_sub(others) as f64 * self.tick_s,
            main_s: main as f64 * self.tick_s,
            bytes: dir_bytes(&self.dir),
        });
        true
    }

    /// Usage between the first sample at or after `from_ns` and the last at or before `to_ns`.
    pub fn usage(&self, from_ns: u64, to_ns: u64) -> Usage {
        let first = self.samples.iter().find(|s| s.at_ns >= from_ns);
        let last = self.samples.iter().rev().find(|s| s.at_ns <= to_ns);
        match (first, last) {
            (Some(a), Some(b)) if b.at_ns > a.at_ns => {
                let seconds = (b.at_ns - a.at_ns) as f64 / 1e9;
                Usage {
                    seconds,
                    cpu_pct: (b.cpu_s - a.cpu_s) / seconds * 100.0,
                    writer_pct: (b.writer_s - a.writer_s) / seconds * 100.0,
                    main_pct: (b.main_s - a.main_s) / seconds * 100.0,
                    bytes_per_s: b.bytes.saturating_sub(a.bytes) as f64 / seconds,
                }
            }
            _ => Usage::default(),
        }
    }
}

/// utime + stime of a `/proc/.../stat` file, in clock ticks.
fn stat_ticks(path: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    parse_stat_ticks(&text)
}

/// The command name may hold spaces and parentheses: the fields start after the last `)`.
/// utime and stime are fields 14 and 15, the 12th and 13th after it.
fn parse_stat_ticks(text: &str) -> Option<u64> {
    let (_, rest) = text.rsplit_once(')')?;
    let mut fields = rest.split_whitespace().skip(11);
    let utime: u64 = fields.next()?.parse().ok()?;
    let stime: u64 = fields.next()?.parse().ok()?;
    Some(utime + stime)
}

/// CPU ticks of the process's live threads whose name `pick` accepts.
fn thread_ticks(pid: u32, pick: impl Fn(&str) -> bool) -> Option<u64> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).ok()?;
    let mut total = 0;
    for task in tasks.filter_map(Result::ok) {
        let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
        if pick(comm.trim_end()) {
            total += stat_ticks(&task.path().join("stat").display().to_string()).unwrap_or(0);
        }
    }
    Some(total)
}

/// `getconf CLK_TCK` (the unit of /proc's CPU times); 100, Linux's value, if it cannot say.
fn clock_ticks_per_s() -> f64 {
    Command::new("getconf")
        .arg("CLK_TCK")
        .output()
        .ok()
        .and_then(|o| {
            String::from_utf8_lossy(&o.stdout)
                .trim()
                .parse::<f64>()
                .ok()
        })
        .filter(|t| *t > 0.0)
        .unwrap_or(100.0)
}

/// Bytes of every file under `dir`.
pub fn dir_bytes(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .filter_map(Result::ok)
        .map(|e| match e.metadata() {
            Ok(m) if m.is_dir() => dir_bytes(&e.path()),
            Ok(m) => m.len(),
            Err(_) => 0,
        })
        .sum()
}

/// `/proc/loadavg`'s 1, 5 and 15 minute averages.
pub fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|t| t.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// MB/s of a plain sequential write of `mib` MiB in 4 MiB blocks into `dir`, synced at the end
/// (the recorder's writes, too, go through the page cache and are synced when a file closes).
pub fn disk_write_mb_s(dir: &Path, mib: usize) -> anyhow::Result<f64> {
    let path = dir.join("disk-anchor.bin");
    let block: Vec<u8> = (0..4usize << 20).map(|i| (i * 131 % 251) as u8).collect();
    let start = Instant::now();
    let mut file = std::fs::File::create(&path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    for _ in 0..mib.div_ceil(4) {
        file.write_all(&block)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    file.sync_all()?;
    let seconds = start.elapsed().as_secs_f64();
    drop(file);
    let _ = std::fs::remove_file(&path);
    Ok((mib.div_ceil(4) * 4) as f64 * 1.048_576 / seconds)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_fields_after_a_name_with_spaces_and_parentheses() {
        let line = "4242 (hitl (re) x) S 1 2 3 4 5 6 7 8 9 10 250 31 0 0 20 0 9 0 100 0 0";
        assert_eq!(parse_stat_ticks(line), Some(281));
        assert_eq!(parse_stat_ticks("4242 (x) S 1 2"), None);
    }

    #[test]
    fn this_process_is_seen_and_its_cpu_grows() {
        let dir = std::env::temp_dir().join(format!("hitl-watch-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a"), [0u8; 1000]).unwrap();
        let mut watch = Watch::new(std::process::id(), &dir);
        assert!(watch.poll());
        let until = Instant::now() + std::time::Duration::from_millis(300);
        let mut spin = 0u64;
        while Instant::now() < until {
            spin = spin.wrapping_add(1);
        }
        assert!(spin > 0 && watch.poll());
        let usage = watch.usage(0, u64::MAX);
        assert!(usage.cpu_pct > 10.0, "{usage:?}");
        assert_eq!(watch.samples[0].bytes, 1000);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(!Watch::new(u32::MAX, &dir).poll());
    }
}
