//! One engine process and its protocol: a JSON request per line on its stdin, a JSON reply per
//! line on its stdout, raw bytes after a reply that announces them (`"bytes": n`). Its stderr is
//! the sim's, so what PyFlyt says reaches the flow's log under the sim's name. Dropping a worker
//! closes its stdin, which ends it, and reaps it.

use std::{
    io::{BufRead, BufReader, Read, Write},
    path::Path,
    process::{Child, ChildStdin, ChildStdout, Command, Stdio},
};

use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value;

use super::{PyflytError, Scripts};

/// A reply announcing more than this many bytes is not a frame (8192² grey pixels).
const MAX_FRAME_BYTES: u64 = 8192 * 8192;

pub(crate) struct Worker {
    role: &'static str,
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    line: String,
}

impl Worker {
    /// Starts `python worker.py role` and sends it `init` (its answer is read by [`Worker::ready`]).
    pub(crate) fn start(
        python: &Path,
        scripts: &Scripts,
        role: &'static str,
        init: &impl Serialize,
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
        let mut worker = Worker {
            role,
            child,
            stdin: Some(stdin),
            stdout: BufReader::new(stdout),
            line: String::new(),
        };
        worker.send(init)?;
        Ok(worker)
    }

    /// The answer to `init`: what the process reports about itself, or why it cannot run
    /// (a missing package says which, with `python` to name the environment).
    pub(crate) fn ready(&mut self, python: &Path) -> Result<Value, PyflytError> {
        let reply = self.reply()?;
        if reply.get("missing").and_then(Value::as_bool) == Some(true) {
            return Err(PyflytError::Missing {
                role: self.role,
                python: python.to_owned(),
                message: error_text(&reply),
            });
        }
        self.ok(reply)
    }

    /// One request, one typed reply.
    pub(crate) fn ask<R: DeserializeOwned>(
        &mut self,
        request: &impl Serialize,
    ) -> Result<R, PyflytError> {
        self.send(request)?;
        let reply = self.reply()?;
        let reply = self.ok(reply)?;
        serde_json::from_value(reply).map_err(|e| self.protocol(e.to_string()))
    }

    /// One request whose reply announces `bytes` that follow it, read into `into`.
    pub(crate) fn ask_bytes<R: DeserializeOwned>(
        &mut self,
        request: &impl Serialize,
        into: &mut Vec<u8>,
    ) -> Result<R, PyflytError> {
        self.send(request)?;
        let reply = self.reply()?;
        let reply = self.ok(reply)?;
        let bytes = reply.get("bytes").and_then(Value::as_u64).unwrap_or(0);
        if bytes > MAX_FRAME_BYTES {
            return Err(self.protocol(format!("a frame of {bytes} bytes")));
        }
        into.clear();
        let read = (&mut self.stdout)
            .take(bytes)
            .read_to_end(into)
            .map_err(|e| self.ended(Some(e)))?;
        if read as u64 != bytes {
            return Err(self.ended(None));
        }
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
            Err(e) => Err(self.ended(Some(e))),
        }
    }

    fn reply(&mut self) -> Result<Value, PyflytError> {
        self.line.clear();
        match self.stdout.read_line(&mut self.line) {
            Ok(0) => Err(self.ended(None)),
            Ok(_) => serde_json::from_str(&self.line).map_err(|e| {
                let line = self.line.trim_end().to_owned();
                self.protocol(format!("{e} in {line:?}"))
            }),
            Err(e) => Err(self.ended(Some(e))),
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

    /// The process is gone (or its pipe broke): how it ended, once it has.
    fn ended(&mut self, io: Option<std::io::Error>) -> PyflytError {
        self.stdin = None;
        let status = match self.child.wait() {
            Ok(status) => status.to_string(),
            Err(e) => format!("cannot tell how: {e}"),
        };
        let status = match io {
            Some(e) => format!("{status}; {e}"),
            None => status,
        };
        PyflytError::Ended {
            role: self.role,
            status,
        }
    }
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
        // End of input ends its loop; it has nothing to save.
        self.stdin = None;
        if !matches!(self.child.try_wait(), Ok(Some(_))) {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}
