//! `hitl-flow up --events json` under test: the launcher's machine-readable events read from its
//! stdout as typed [`FlowEvent`]s, its log lines (stderr) collected beside them and echoed for a
//! failing test's output. A test waits for the event it needs, with a timeout — not for the
//! wording of a log line; it waits for a line ([`UpEvents::wait_line`]) only for what no event
//! says (an operator's own report), and reads [`UpEvents::lines`] where the wording itself is what
//! it checks.

use std::{
    io::{BufRead, BufReader, Read},
    process::{Child, Command, ExitStatus, Stdio},
    sync::mpsc::{self, Receiver, RecvTimeoutError},
    time::{Duration, Instant},
};

pub use hitl_launch::supervise::FlowEvent;

use crate::{bin, free_port, repo, send_signal};

/// What the launcher said: an event (stdout), a log line (stderr), or a stdout line that is
/// no event (a bug: stdout must carry events only).
#[derive(Debug)]
enum Out {
    Event(FlowEvent),
    Line(String),
    NotAnEvent(String),
}

/// A running `hitl-flow up … --events json` on its own router port; killed when dropped.
pub struct UpEvents {
    pub child: Child,
    pub port: u16,
    /// Both streams, in the order they arrived; disconnected once both have ended.
    out: Receiver<Out>,
    /// Every event so far, in order.
    pub seen: Vec<FlowEvent>,
    /// Every log line so far, in order.
    lines: Vec<String>,
}

impl UpEvents {
    /// Starts `hitl-flow ARGS --events json` (ARGS begins with `up`) on a free port.
    pub fn start(args: &[&str]) -> UpEvents {
        Self::start_on(free_port(), args)
    }

    /// Starts `hitl-flow ARGS --events json` with its router on `port`.
    pub fn start_on(port: u16, args: &[&str]) -> UpEvents {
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
        let stderr = child.stderr.take().expect("piped stderr");
        read_lines(
            stdout,
            "events",
            tx.clone(),
            |line| match serde_json::from_str::<FlowEvent>(&line) {
                Ok(event) => Out::Event(event),
                Err(_) => Out::NotAnEvent(line),
            },
        );
        read_lines(stderr, "log", tx, Out::Line);
        UpEvents {
            child,
            port,
            out,
            seen: Vec::new(),
            lines: Vec::new(),
        }
    }

    /// `up` of the embedded default (dataflows/sim-goto-tag.yaml) for `episodes` episodes,
    /// stopped after `timeout_s` at the latest (as [`crate::fly_the_default`], with events).
    pub fn fly_the_default(episodes: u64, timeout_s: u64) -> UpEvents {
        let flow = repo().join("dataflows/sim-goto-tag.yaml");
        Self::start(&[
            "up",
            &flow.to_string_lossy(),
            "--episodes",
            &episodes.to_string(),
            "--timeout",
            &timeout_s.to_string(),
        ])
    }

    /// The first event, already seen or new, for which `matches` holds. Panics on timeout, when
    /// the launcher's output ends without it, or when stdout carries a line that is no event.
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
            match self.next(deadline) {
                Ok(Out::Event(event)) if matches(&event) => return event,
                Ok(_) => {}
                Err(RecvTimeoutError::Timeout) => panic!(
                    "no {what} within {timeout:?}; events so far: {:#?}",
                    self.seen
                ),
                Err(RecvTimeoutError::Disconnected) => panic!(
                    "up's output ended without {what}; events so far: {:#?}",
                    self.seen
                ),
            }
        }
    }

    /// The pid of `operator`'s newest start so far, or of its first one to come.
    pub fn started(&mut self, operator: &str, timeout: Duration) -> u32 {
        let is_start = |e: &FlowEvent| matches!(e, FlowEvent::OperatorStarted { operator: o, .. } if o == operator);
        self.drain();
        let event = match self.seen.iter().rev().find(|e| is_start(e)) {
            Some(event) => event.clone(),
            None => self.wait_new(&format!("'{operator}' started"), timeout, is_start),
        };
        match event {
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

    /// The first log line, already seen or new, that contains `needle` — for what no event
    /// says. Panics with every line seen on timeout or when the output ends without it.
    pub fn wait_line(&mut self, needle: &str, timeout: Duration) -> String {
        if let Some(line) = self.lines.iter().find(|l| l.contains(needle)) {
            return line.clone();
        }
        let deadline = Instant::now() + timeout;
        loop {
            match self.next(deadline) {
                Ok(Out::Line(line)) if line.contains(needle) => return line,
                Ok(_) => {}
                Err(e) => panic!(
                    "no line containing {needle:?} ({}); lines so far:\n{}",
                    match e {
                        RecvTimeoutError::Timeout => format!("within {timeout:?}"),
                        RecvTimeoutError::Disconnected => "up's output ended".into(),
                    },
                    self.lines.join("\n")
                ),
            }
        }
    }

    /// Every log line so far (all of them once [`UpEvents::wait_exit`] returned).
    pub fn lines(&mut self) -> &[String] {
        self.drain();
        &self.lines
    }

    /// The log lines so far as one text, for assertions and failure messages.
    pub fn output(&mut self) -> String {
        self.lines().join("\n")
    }

    pub fn signal(&self, signal: libc::c_int) {
        send_signal(self.child.id(), signal);
    }

    /// Reads events and lines until both streams end and returns the exit status; kills and
    /// panics on timeout.
    pub fn wait_exit(&mut self, timeout: Duration) -> ExitStatus {
        let deadline = Instant::now() + timeout;
        loop {
            match self.next(deadline) {
                Ok(_) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return self.child.wait().expect("wait for up");
                }
                Err(RecvTimeoutError::Timeout) => {
                    let _ = self.child.kill();
                    panic!(
                        "up did not exit within {timeout:?}; events: {:#?}\nlines:\n{}",
                        self.seen,
                        self.lines.join("\n")
                    );
                }
            }
        }
    }

    /// The next thing up said before `deadline`, recorded.
    fn next(&mut self, deadline: Instant) -> Result<Out, RecvTimeoutError> {
        let out = self
            .out
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))?;
        self.record(&out);
        Ok(out)
    }

    /// Records what has arrived without waiting.
    fn drain(&mut self) {
        while let Ok(out) = self.out.try_recv() {
            self.record(&out);
        }
    }

    fn record(&mut self, out: &Out) {
        match out {
            Out::Event(event) => self.seen.push(event.clone()),
            Out::Line(line) => self.lines.push(line.clone()),
            Out::NotAnEvent(line) => {
                panic!("stdout of `up --events json` carried a line that is no event: {line:?}")
            }
        }
    }
}

/// Reads `stream` line by line on a thread of its own, echoing each as `  {label}| line` and
/// sending it on as `to_out` makes it.
fn read_lines(
    stream: impl Read + Send + 'static,
    label: &'static str,
    tx: mpsc::Sender<Out>,
    to_out: impl Fn(String) -> Out + Send + 'static,
) {
    std::thread::Builder::new()
        .name(format!("e2e-{label}"))
        .spawn(move || {
            for line in BufReader::new(stream).lines().map_while(Result::ok) {
                eprintln!("  {label}| {line}");
                let _ = tx.send(to_out(line));
            }
        })
        .expect("reader thread");
}

impl Drop for UpEvents {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
