//! A child process whose output is collected line by line as it comes, so a test waits for
//! what the process says (a line, its exit) with a timeout instead of sleeping.

use std::{
    io::{BufRead, BufReader, Read},
    process::{Child, Command, ExitStatus, Stdio},
    sync::mpsc::{self, Receiver, RecvTimeoutError},
    time::{Duration, Instant},
};

use crate::send_signal;

/// A running child, its stdout and stderr lines collected in one stream. Killed when dropped
/// (also when the test fails).
pub struct Collected {
    pub child: Child,
    lines: Receiver<String>,
    /// Every line read so far, stdout and stderr interleaved as they arrived.
    pub seen: Vec<String>,
}

impl Collected {
    /// Spawns `command` with its output piped and no input. Each line is echoed to stderr as
    /// `  {label}| line`, so a failing test's captured output shows who said what.
    pub fn spawn(command: &mut Command, label: &str) -> Collected {
        let mut child = command
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {command:?}: {e}"));
        // Unbounded on purpose: a full channel would block the reader, then the process's own
        // logging, and stall the very process under test while the test is busy elsewhere.
        #[allow(clippy::disallowed_methods, reason = "see above")]
        let (tx, lines) = mpsc::channel();
        let streams = [
            child
                .stdout
                .take()
                .map(|s| Box::new(s) as Box<dyn Read + Send>),
            child
                .stderr
                .take()
                .map(|s| Box::new(s) as Box<dyn Read + Send>),
        ];
        for stream in streams.into_iter().flatten() {
            let (tx, label) = (tx.clone(), label.to_owned());
            std::thread::Builder::new()
                .name("e2e-output".into())
                .spawn(move || {
                    for line in BufReader::new(stream).lines().map_while(Result::ok) {
                        eprintln!("  {label}| {line}");
                        let _ = tx.send(line);
                    }
                })
                .unwrap_or_else(|e| panic!("cannot start a reader thread: {e}"));
        }
        Collected {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Sends `signal` to the process.
    pub fn signal(&self, signal: libc::c_int) {
        send_signal(self.pid(), signal);
    }

    /// Waits for a line containing `needle`, already seen or new. Panics with everything seen
    /// so far on timeout, or at once when the process has closed its output without saying it
    /// (it ended: waiting longer cannot help).
    pub fn wait_for(&mut self, needle: &str, timeout: Duration) -> String {
        if let Some(line) = self.seen.iter().find(|l| l.contains(needle)) {
            return line.clone();
        }
        self.wait_for_new(needle, timeout)
    }

    /// Like [`Collected::wait_for`], for a line that has not been seen yet.
    pub fn wait_for_new(&mut self, needle: &str, timeout: Duration) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if line.contains(needle) {
                        return line;
                    }
                }
                Err(RecvTimeoutError::Timeout) => panic!(
                    "no new line containing {needle:?} within {timeout:?}; output:\n{}",
                    self.output()
                ),
                Err(RecvTimeoutError::Disconnected) => panic!(
                    "the output ended ({}) without a line containing {needle:?}; output:\n{}",
                    self.status(),
                    self.output()
                ),
            }
        }
    }

    /// The pid in the line `… {prefix} (pid N)` (`started 'sim'`, `drone1 | started 'sim'`).
    pub fn pid_after(&mut self, prefix: &str, timeout: Duration) -> u32 {
        let line = self.wait_for(&format!("{prefix} (pid "), timeout);
        let after = line.rsplit("(pid ").next().unwrap_or_default();
        after
            .trim_end_matches(')')
            .parse()
            .unwrap_or_else(|_| panic!("no pid in {line:?}"))
    }

    /// Waits for the process to exit, collecting the rest of its output; kills it and panics
    /// with its output on timeout.
    pub fn wait_exit(&mut self, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait().ok().flatten() {
                // Drain what the reader threads still hold.
                while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) {
                    self.seen.push(line);
                }
                return status;
            }
            match self.lines.recv_timeout(Duration::from_millis(20)) {
                Ok(line) => self.seen.push(line),
                Err(_) if Instant::now() > deadline => {
                    let _ = self.child.kill();
                    panic!(
                        "did not exit within {timeout:?}; output:\n{}",
                        self.output()
                    );
                }
                Err(_) => {}
            }
        }
    }

    /// All output so far as one string.
    pub fn output(&self) -> String {
        self.seen.join("\n")
    }

    /// How the process ended, for messages, or that it still runs a second after closing its
    /// output (it may close it itself, or a child of its may hold it).
    fn status(&mut self) -> String {
        let deadline = Instant::now() + Duration::from_secs(1);
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => return status.to_string(),
                Ok(None) if Instant::now() < deadline => {
                    // Polling the exit of a process whose output has just closed.
                    std::thread::sleep(Duration::from_millis(10));
                }
                Ok(None) => return "still running".into(),
                Err(e) => return format!("status unknown: {e}"),
            }
        }
    }
}

impl Drop for Collected {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
