//! A helper process that an operator drives over pipes: a JSON request per line on its stdin, a
//! JSON reply per line on its stdout, raw bytes after a reply that announces them (`"bytes": n`).
//! Its stderr is the operator's, so what it says reaches the flow's log under the operator's
//! name. For a library that only has Python bindings (PyFlyt, Olympe): the operator keeps its
//! loop, its safety logic and its messages in Rust, and asks the process for one thing at a time.
//! The Python half of the protocol is [`Scripts`]' `hitl_worker.py`.
//!
//! Replies are read on a thread of their own and waited for with a deadline: a process that
//! hangs must not hang the operator, whose loop runs the watchdog and answers the e-stop. A
//! process past its deadline is killed and the request fails. Dropping a worker closes its stdin,
//! which ends it, and reaps it.

mod error;
mod scripts;

use std::{
    io::{BufRead, BufReader, Read, Write},
    path::PathBuf,
    process::{Child, ChildStdin, ChildStdout, Command, Stdio},
    sync::mpsc::{Receiver, RecvTimeoutError},
    time::Duration,
};

use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value;

pub use error::WorkerError;
pub use scripts::Scripts;

/// Which process to start, and the words its errors use.
#[derive(Debug, Clone)]
pub struct WorkerSpec {
    /// What the process is, as errors name it: "the PyFlyt physics process".
    pub what: String,
    /// The interpreter of the environment with the library.
    pub python: PathBuf,
    /// The script, and its arguments.
    pub script: PathBuf,
    pub args: Vec<String>,
    /// How to make or repair that environment: "make it with `scripts/setup --with pyflyt`".
    pub setup: String,
    /// Why a process that hangs is killed rather than waited for (said when it is).
    pub hang: String,
}

/// A reply line longer than this is not the protocol.
const MAX_LINE_BYTES: u64 = 1 << 20;
/// After its stdin closes, how long a process has to end before it is killed.
const END_GRACE: Duration = Duration::from_secs(1);

/// A reply, or what ended the reading.
type Reply = Result<(Value, Vec<u8>), String>;

pub struct Worker {
    what: String,
    python: PathBuf,
    setup: String,
    hang: String,
    child: Child,
    stdin: Option<ChildStdin>,
    replies: Receiver<Reply>,
}

impl Worker {
    /// Starts `python -E -s script args…` and sends it `init` (its answer is read by
    /// [`Worker::ready`]). A reply announcing more than `max_payload` bytes breaks the protocol.
    pub fn start(
        spec: WorkerSpec,
        init: &impl Serialize,
        max_payload: u64,
    ) -> Result<Worker, WorkerError> {
        let WorkerSpec {
            what,
            python,
            script,
            args,
            setup,
            hang,
        } = spec;
        let spawned = Command::new(&python)
            // No user site, no PYTHON* variables: the venv's packages and these scripts only.
            .arg("-E")
            .arg("-s")
            .arg(&script)
            .args(&args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn();
        let mut child = match spawned {
            Ok(child) => child,
            Err(source) => {
                return Err(WorkerError::Spawn {
                    what,
                    python,
                    setup,
                    source,
                })
            }
        };
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            return Err(WorkerError::Protocol {
                what,
                message: "its pipes were not opened".into(),
            });
        };
        let thread_name: String = what.trim_start_matches("the ").chars().take(15).collect();
        // One reply in hand at most: the protocol is one request, one reply.
        let (sender, replies) = std::sync::mpsc::sync_channel(1);
        std::thread::Builder::new()
            .name(thread_name)
            .spawn(move || {
                let mut stdout = BufReader::new(stdout);
                loop {
                    let reply = read_reply(&mut stdout, max_payload);
                    let end = reply.is_err();
                    if sender.send(reply).is_err() || end {
                        return;
                    }
                }
            })
            .map_err(|e| WorkerError::Protocol {
                what: what.clone(),
                message: format!("cannot start its reader thread: {e}"),
            })?;
        let mut worker = Worker {
            what,
            python,
            setup,
            hang,
            child,
            stdin: Some(stdin),
            replies,
        };
        worker.send(init)?;
        Ok(worker)
    }

    /// The answer to `init` within `deadline`: what the process reports about itself, or why it
    /// cannot run (a missing package says which, and the environment it is missing from).
    pub fn ready(&mut self, deadline: Duration) -> Result<Value, WorkerError> {
        let (reply, _) = self.reply(deadline)?;
        if reply.get("missing").and_then(Value::as_bool) == Some(true) {
            return Err(WorkerError::Missing {
                what: self.what.clone(),
                python: self.python.clone(),
                message: error_text(&reply),
                setup: self.setup.clone(),
            });
        }
        self.ok(reply)
    }

    /// What the process is, as its errors name it.
    pub fn what(&self) -> &str {
        &self.what
    }

    /// One request, one typed reply within `deadline`.
    pub fn ask<R: DeserializeOwned>(
        &mut self,
        request: &impl Serialize,
        deadline: Duration,
    ) -> Result<R, WorkerError> {
        self.ask_bytes(request, deadline, &mut Vec::new())
    }

    /// One request whose reply may announce bytes that follow it, read into `into`.
    pub fn ask_bytes<R: DeserializeOwned>(
        &mut self,
        request: &impl Serialize,
        deadline: Duration,
        into: &mut Vec<u8>,
    ) -> Result<R, WorkerError> {
        self.send(request)?;
        let (reply, payload) = self.reply(deadline)?;
        let reply = self.ok(reply)?;
        *into = payload;
        serde_json::from_value(reply).map_err(|e| self.protocol(e.to_string()))
    }

    fn send(&mut self, request: &impl Serialize) -> Result<(), WorkerError> {
        let mut text = serde_json::to_vec(request).map_err(|e| self.protocol(e.to_string()))?;
        text.push(b'\n');
        let Some(stdin) = self.stdin.as_mut() else {
            return Err(self.ended(None));
        };
        match stdin.write_all(&text).and_then(|()| stdin.flush()) {
            Ok(()) => Ok(()),
            Err(e) => Err(self.ended(Some(e.to_string()))),
        }
    }

    fn reply(&mut self, deadline: Duration) -> Result<(Value, Vec<u8>), WorkerError> {
        match self.replies.recv_timeout(deadline) {
            Ok(Ok(reply)) => Ok(reply),
            Ok(Err(why)) => Err(self.ended(Some(why))),
            Err(RecvTimeoutError::Disconnected) => Err(self.ended(None)),
            Err(RecvTimeoutError::Timeout) => {
                let _ = self.child.kill();
                Err(WorkerError::Hung {
                    what: self.what.clone(),
                    after: deadline,
                    hang: self.hang.clone(),
                })
            }
        }
    }

    fn ok(&self, reply: Value) -> Result<Value, WorkerError> {
        if reply.get("error").is_some() {
            return Err(WorkerError::Refused {
                what: self.what.clone(),
                message: error_text(&reply),
            });
        }
        Ok(reply)
    }

    /// An answer that is not what the protocol says, in the caller's words.
    pub fn protocol(&self, message: String) -> WorkerError {
        WorkerError::Protocol {
            what: self.what.clone(),
            message,
        }
    }

    /// The process is gone (or its pipe broke): how it ended. It is killed first, so that the
    /// wait is never long (a broken pipe can come from a process that is still alive).
    fn ended(&mut self, why: Option<String>) -> WorkerError {
        self.stdin = None;
        let status = match self.child.try_wait() {
            Ok(Some(status)) => status.to_string(),
            _ => {
                let _ = self.child.kill();
                match self.child.wait() {
                    Ok(status) => status.to_string(),
                    Err(e) => format!("cannot tell how: {e}"),
                }
            }
        };
        let status = match why {
            Some(why) => format!("{status}; {why}"),
            None => status,
        };
        WorkerError::Ended {
            what: self.what.clone(),
            status,
        }
    }
}

/// One reply line and the bytes it announces; `Err` once the stream ends or breaks the protocol.
fn read_reply(stdout: &mut BufReader<ChildStdout>, max_payload: u64) -> Reply {
    let mut line = Vec::new();
    let read = (&mut *stdout)
        .take(MAX_LINE_BYTES)
        .read_until(b'\n', &mut line)
        .map_err(|e| e.to_string())?;
    if read == 0 {
        return Err("its output ended".into());
    }
    if line.last() != Some(&b'\n') {
        return Err(format!("a reply line longer than {MAX_LINE_BYTES} bytes"));
    }
    let reply: Value = serde_json::from_slice(&line).map_err(|e| {
        format!(
            "{e} in the reply {:?}",
            String::from_utf8_lossy(&line).trim_end()
        )
    })?;
    let bytes = reply.get("bytes").and_then(Value::as_u64).unwrap_or(0);
    if bytes > max_payload {
        return Err(format!(
            "a reply announcing {bytes} bytes (at most {max_payload} expected)"
        ));
    }
    let mut payload = Vec::new();
    let got = stdout
        .take(bytes)
        .read_to_end(&mut payload)
        .map_err(|e| e.to_string())?;
    if got as u64 != bytes {
        return Err(format!("{got} of the {bytes} bytes it announced"));
    }
    Ok((reply, payload))
}

fn error_text(reply: &Value) -> String {
    match reply.get("error") {
        Some(Value::String(text)) => text.clone(),
        Some(other) => other.to_string(),
        None => "no reason given".into(),
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // End of input ends its loop: a moment to go by itself, then it is killed.
        self.stdin = None;
        let deadline = std::time::Instant::now() + END_GRACE;
        while std::time::Instant::now() < deadline {
            if matches!(self.child.try_wait(), Ok(Some(_))) {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
