//! `hitl-flow up --events json` under test: the launcher's machine-readable events read from its
//! stdout as typed [`FlowEvent`]s, its log lines (stderr) echoed for a failing test's output. A
//! test waits for the event it needs, with a timeout — not for the wording of a log line.

use std::{
    io::{BufRead, BufReader},
    process::{Child, Command, ExitStatus, Stdio},
    sync::mpsc::{self, Receiver, RecvTimeoutError},
    time::{Duration, Instant},
};

pub use hitl_launch::supervise::FlowEvent;

use crate::{bin, free_port, send_signal};

/// What the launcher's stdout carried: an event, or a line that is not one (a bug: stdout
/// must carry events only).
#[derive(Debug)]
enum Out {
    Event(FlowEvent),
    NotAnEvent(String),
}

/// A running `hitl-flow up … --events json` on a private router port; killed when dropped.
pub struct UpEvents {
    pub child: Child,
    pub port: u16,
    out: Receiver<Out>,
    /// Every event so far, in order.
    pub seen: Vec<FlowEvent>,
}

impl UpEvents {
    /// Starts `hitl-flow up ARGS --events json` on a free port.
    pub fn start(args: &[&str]) -> UpEvents {
        let port = free_port();
        let mut child = Command::new(bin())
            .args(args)
            .args(["--events", "json"])
            .env("HITL_ROUTER_PORT", port.to_string())
            .env("NO_COLOR", "1")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start hitl-flow up: {e}"));
        // Unbounded on purpose: a full channel would stall the launcher's own output.
        #[allow(clippy::disallowed_methods, reason = "see above")]
        let (tx, out) = mpsc::channel();
        let stdout = child.stdout.take().expect("piped stdout");
        std::thread::Builder::new()
            .name("e2e-events".into())
            .spawn(move || {
                for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                    eprintln!("  events| {line}");
                    let out = match serde_json::from_str::<FlowEvent>(&line) {
                        Ok(event) => Out::Event(event),
                        Err(_) => Out::NotAnEvent(line),
                    };
                    let _ = tx.send(out);
                }
            })
            .expect("reader thread");
        let stderr = child.stderr.take().expect("piped stderr");
        std::thread::Builder::new()
            .name("e2e-log".into())
            .spawn(move || {
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    eprintln!("  log| {line}");
                }
            })
            .expect("reader thread");
        UpEvents {
            child,
            port,
            out,
            seen: Vec::new(),
        }
    }

    /// The first event, already seen or new, for which `matches` holds. Panics on timeout, when
    /// the launcher's stdout ends without it, or when stdout carries a line that is no event.
    pub fn wait(
        &mut self,
        what: &str,
        timeout: Duration,
        matches: impl Fn(&FlowEvent) -> bool,
    ) -> FlowEvent {
        if let Some(event) = self.seen.iter().find(|e| matches(e)) {
            return event.clone();
        }
        self.wait_new(what, timeout, matches)
    }

    /// Like [`UpEvents::wait`], for an event not seen yet.
    pub fn wait_new(
        &mut self,
        what: &str,
        timeout: Duration,
        matches: impl Fn(&FlowEvent) -> bool,
    ) -> FlowEvent {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.out.recv_timeout(left) {
                Ok(Out::Event(event)) => {
                    self.seen.push(event.clone());
                    if matches(&event) {
                        return event;
                    }
                }
                Ok(Out::NotAnEvent(line)) => {
                    panic!("stdout of `up --events json` carried a line that is no event: {line:?}")
                }
                Err(RecvTimeoutError::Timeout) => {
                    panic!(
                        "no {what} within {timeout:?}; events so far: {:#?}",
                        self.seen
                    )
                }
                Err(RecvTimeoutError::Disconnected) => panic!(
                    "up's stdout ended without {what}; events so far: {:#?}",
                    self.seen
                ),
            }
        }
    }

    /// The pid of `operator`'s newest start.
    pub fn started(&mut self, operator: &str, timeout: Duration) -> u32 {
        match self.wait(
            &format!("'{operator}' started"),
            timeout,
            |e| matches!(e, FlowEvent::OperatorStarted { operator: o, .. } if o == operator),
        ) {
            FlowEvent::OperatorStarted { pid, .. } => pid,
            _ => unreachable!("matched above"),
        }
    }

    /// Waits until `operator`'s node is on the network (its liveliness token).
    pub fn ready(&mut self, operator: &str, timeout: Duration) {
        self.wait(
            &format!("'{operator}' ready"),
            timeout,
            |e| matches!(e, FlowEvent::OperatorReady { operator: o } if o == operator),
        );
    }

    pub fn signal(&self, signal: libc::c_int) {
        send_signal(self.child.id(), signal);
    }

    /// Reads events until stdout ends and returns the exit status; kills and panics on timeout.
    pub fn wait_exit(&mut self, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.out.recv_timeout(left) {
                Ok(Out::Event(event)) => self.seen.push(event),
                Ok(Out::NotAnEvent(line)) => {
                    panic!("stdout of `up --events json` carried a line that is no event: {line:?}")
                }
                Err(RecvTimeoutError::Disconnected) => {
                    return self.child.wait().expect("wait for up");
                }
                Err(RecvTimeoutError::Timeout) => {
                    let _ = self.child.kill();
                    panic!(
                        "up did not exit within {timeout:?}; events: {:#?}",
                        self.seen
                    );
                }
            }
        }
    }
}

impl Drop for UpEvents {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
