//! One engine process and its protocol: a JSON request per line on its stdin, a JSON reply per
//! line on its stdout, raw bytes after a reply that announces them (`"bytes": n`). Its stderr is
//! the sim's, so what PyFlyt says reaches the flow's log under the sim's name.
//!
//! Replies are read on a thread of their own and waited for with a deadline: an engine that
//! hangs must not hang the sim, whose loop runs the watchdog and answers the e-stop. A process
//! past its deadline is killed and the request fails. Dropping a worker closes its stdin, which
//! ends it, and reaps it.

use std::{
    io::{BufRead, BufReader, Read, Write},
    path::Path,
    process::{Child, ChildStdin, ChildStdout, Command, Stdio},
    sync::mpsc::{Receiver, RecvTimeoutError},
    time::Duration,
};

use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value;

use super::{PyflytError, Scripts};

/// A reply line longer than this is not the protocol.
const MAX_LINE_BYTES: u64 = 1 << 20;
/// How long an engine may take to start: PyFlyt compiles its controllers on its first step.
pub(crate) const START_DEADLINE: Duration = Duration::from_secs(120);
/// After its stdin closes, how long an engine has to end before it is killed.
const END_GRACE: Duration = Duration::from_secs(1);

/// A reply, or what ended the reading.
type Reply = Result<(Value, Vec<u8>), String>;

pub(crate) struct Worker {
    role: &'static str,
    child: Child,
    stdin: Option<ChildStdin>,
    replies: Receiver<Reply>,
}

impl Worker {
    /// Starts `python worker.py role` and sends it `init` (its answer is read by [`Worker::ready`]).
    /// A reply announcing more than `max_payload` bytes breaks the protocol.
    pub(crate) fn start(
        python: &Path,
        scripts: &Scripts,
        role: &'static str,
        init: &impl Serialize,
        max_payload: u64,
    ) -> Result<Worker, PyflytError> {
        let mut child = Command::new(python)
            // No user site, no PYTHON* variables: the venv's packages and these scripts only.
            .arg("-E")
            .arg("-s")
            .arg(scripts.worker())
            .arg(role)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|source| PyflytError::Spawn {
                role,
                python: python.to_owned(),
                source,
            })?;
        let (Some(stdin), Some(stdout)) = (child.stdin.take(), child.stdout.take()) else {
            return Err(PyflytError::Protocol {
                role,
                message: "its pipes were not opened".into(),
            });
        };
        // One reply in hand at most: the protocol is one request, one reply.
        let (sender, replies) = std::sync::mpsc::sync_channel(1);
        std::thread::Builder::new()
            .name(format!("pyflyt-{role}"))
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
            .map_err(|e| PyflytError::Protocol {
                role,
                message: format!("cannot start its reader thread: {e}"),
            })?;
        let mut worker = Worker {
            role,
            child,
            stdin: Some(stdin),
            replies,
        };
        worker.send(init)?;
        Ok(worker)
    }

    /// The answer to `init`: what the process reports about itself, or why it cannot run
    /// (a missing package says which, with `python` to name the environment).
    pub(crate) fn ready(&mut self, python: &Path) -> Result<Value, PyflytError> {
        let (reply, _) = self.reply(START_DEADLINE)?;
        if reply.get("missing").and_then(Value::as_bool) == Some(true) {
            return Err(PyflytError::Missing {
                role: self.role,
                python: python.to_owned(),
                message: error_text(&reply),
            });
        }
        self.ok(reply)
    }

    /// One request, one typed reply within `deadline`.
    pub(crate) fn ask<R: DeserializeOwned>(
        &mut self,
        request: &impl Serialize,
        deadline: Duration,
    ) -> Result<R, PyflytError> {
        self.ask_bytes(request, deadline, &mut Vec::new())
    }

    /// One request whose reply may announce bytes that follow it, read into `into`.
    pub(crate) fn ask_bytes<R: DeserializeOwned>(
        &mut self,
        request: &impl Serialize,
        deadline: Duration,
        into: &mut Vec<u8>,
    ) -> Result<R, PyflytError> {
        self.send(request)?;
        let (reply, payload) = self.reply(deadline)?;
        let reply = self.ok(reply)?;
        *into = payload;
        serde_json::from_value(reply).map_err(|e| self.protocol(e.to_string()))
    }

    fn send(&mut self, request: &impl Serialize) -> Result<(), PyflytError> {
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

    fn reply(&mut self, deadline: Duration) -> Result<(Value, Vec<u8>), PyflytError> {
        match self.replies.recv_timeout(deadline) {
            Ok(Ok(reply)) => Ok(reply),
            Ok(Err(why)) => Err(self.ended(Some(why))),
            Err(RecvTimeoutError::Disconnected) => Err(self.ended(None)),
            Err(RecvTimeoutError::Timeout) => {
                let _ = self.child.kill();
                Err(PyflytError::Hung {
                    role: self.role,
                    after: deadline,
                })
            }
        }
    }

    fn ok(&self, reply: Value) -> Result<Value, PyflytError> {
        if reply.get("error").is_some() {
            return Err(PyflytError::Refused {
                role: self.role,
                message: error_text(&reply),
            });
        }
        Ok(reply)
    }

    fn protocol(&self, message: String) -> PyflytError {
        PyflytError::Protocol {
            role: self.role,
            message,
        }
    }

    /// The process is gone (or its pipe broke): how it ended. It is killed first, so that the
    /// wait is never long (a broken pipe can come from a process that is still alive).
    fn ended(&mut self, why: Option<String>) -> PyflytError {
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
        PyflytError::Ended {
            role: self.role,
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
