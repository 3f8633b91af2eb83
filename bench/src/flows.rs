//! Generated flows for `hitl-bench override`, `chain` and `record`: operators taken from a shipped flow
//! file, a measuring `run:` operator (the *probe*, `hitl-bench` itself) added, written to a
//! scratch directory and run with `hitl-flow up --until <probe>`. The probe writes its report
//! to a file; `up` ends the flow when the probe is done.

use std::{
    fs::File,
    path::{Path, PathBuf},
    process::{Child, Command, Stdio},
    time::{Duration, Instant},
};

use anyhow::Context;
use hitl_launch::spec::{self, Dataflow, Exec, InputSpec, OperatorSpec};
use hitl_sdk::InputMode;
use serde::de::DeserializeOwned;
use serde_json::{json, Map, Value};

/// A directory for one benchmark's flow files, reports and logs; removed when dropped unless
/// [`Scratch::keep`] was called (`--keep`, or a failure worth reading the logs of).
pub struct Scratch {
    pub dir: PathBuf,
    keep: bool,
}

impl Scratch {
    pub fn new(what: &str) -> anyhow::Result<Scratch> {
        let dir =
            std::env::temp_dir().join(format!("hitl-flow-bench-{what}-{}", std::process::id()));
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        Ok(Scratch { dir, keep: false })
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    pub fn keep(&mut self) {
        self.keep = true;
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if self.keep {
            eprintln!(
                "flow files, reports and logs kept in {}",
                self.dir.display()
            );
        } else {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

/// Loads and validates a shipped flow file.
pub fn load(path: &Path) -> anyhow::Result<Dataflow> {
    spec::load(path, &crate::builtins::all())
        .map_err(|d| anyhow::anyhow!("{}: not a valid dataflow:\n{d}", path.display()))
}

/// The flow's operator of built-in kind `kind`.
pub fn of_kind<'a>(dataflow: &'a Dataflow, kind: &str) -> anyhow::Result<&'a OperatorSpec> {
    dataflow
        .operators
        .iter()
        .find(|op| op.exec == Exec::Builtin(kind.into()))
        .ok_or_else(|| anyhow::anyhow!("{}: no operator of kind '{kind}'", dataflow.path.display()))
}

/// An input in the long form.
pub fn input(from: &str, mode: Option<InputMode>, queue: Option<usize>) -> Value {
    let mut input = json!({ "from": from });
    if let Some(mode) = mode {
        input["mode"] = json!(mode);
    }
    if let Some(queue) = queue {
        input["queue"] = json!(queue);
    }
    input
}

/// `op` as it would be written in a flow file, with params that name a file or directory
/// relative to `base` made absolute, and only the inputs `keep` accepts.
pub fn operator(op: &OperatorSpec, base: &Path, keep: impl Fn(&InputSpec) -> bool) -> Value {
    let mut out = Map::new();
    match &op.exec {
        Exec::Builtin(kind) => {
            out.insert("op".into(), json!(kind));
        }
        Exec::Run(words) => {
            out.insert("run".into(), json!(words));
        }
    }
    let inputs: Map<String, Value> = op
        .inputs
        .iter()
        .filter(|i| keep(i))
        .map(|i| {
            let from = format!("{}/{}", i.from_operator, i.from_output);
            let mut value = input(&from, i.mode, i.queue);
            if let Some(ty) = &i.r#type {
                value["type"] = json!(ty);
            }
            // An input a `"**"` expanded is named after its source (`sim/state`), which is no
            // name a flow file may give: written back, it becomes `sim.state`.
            (i.name.replace('/', "."), value)
        })
        .collect();
    out.insert("inputs".into(), Value::Object(inputs));
    if !op.outputs.is_empty() {
        let outputs: Map<String, Value> = op
            .outputs
            .iter()
            .map(|o| {
                (
                    o.name.clone(),
                    o.r#type.clone().map_or(Value::Null, Value::String),
                )
            })
            .collect();
        out.insert("outputs".into(), Value::Object(outputs));
    }
    if !op.params.is_null() {
        out.insert("params".into(), absolute(&op.params, base));
    }
    if op.critical {
        out.insert("critical".into(), json!(true));
    }
    if !op.env.is_empty() {
        out.insert("env".into(), json!(op.env));
    }
    Value::Object(out)
}

/// Every string in `value` that names an existing file or directory relative to `base`, made
/// absolute (the generated flow lives elsewhere). Symbolic links stay: a venv's `bin/python` is
/// one, and resolved it is the system's interpreter without the venv's packages.
fn absolute(value: &Value, base: &Path) -> Value {
    match value {
        Value::String(s) if !s.is_empty() && Path::new(s).is_relative() => {
            let path = base.join(s);
            match std::path::absolute(&path) {
                Ok(path) if path.exists() => Value::String(path.display().to_string()),
                _ => value.clone(),
            }
        }
        Value::Array(items) => Value::Array(items.iter().map(|v| absolute(v, base)).collect()),
        Value::Object(map) => Value::Object(
            map.iter()
                .map(|(k, v)| (k.clone(), absolute(v, base)))
                .collect(),
        ),
        other => other.clone(),
    }
}

/// Writes a flow (JSON is YAML) and checks it as `up` will.
pub fn write(path: &Path, flow: &Value) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(flow)?;
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))?;
    load(path).map(|_| ())
}

/// A running `hitl-flow up`, its output going to a log file.
pub struct Up {
    child: Child,
    log: PathBuf,
}

impl Up {
    /// `hitl-flow up FILE --until PROBE`, stopped by `up` itself after `timeout`.
    pub fn start(file: &Path, port: u16, until: &str, timeout: Duration) -> anyhow::Result<Up> {
        Up::start_with_grace(file, port, until, timeout, 2)
    }

    /// [`Up::start`] giving each operator `grace_s` seconds to exit once stopped (a recorder
    /// with a full queue needs more than 2 to write it out).
    pub fn start_with_grace(
        file: &Path,
        port: u16,
        until: &str,
        timeout: Duration,
        grace_s: u32,
    ) -> anyhow::Result<Up> {
        Up::spawn(
            file,
            port,
            &["--until", until, "--grace", &grace_s.to_string()],
            timeout,
        )
    }

    /// `hitl-flow up FILE --episodes N`: the flow ends after its N-th episode.
    pub fn start_for_episodes(
        file: &Path,
        port: u16,
        episodes: u64,
        timeout: Duration,
    ) -> anyhow::Result<Up> {
        Up::spawn(file, port, &["--episodes", &episodes.to_string()], timeout)
    }

    fn spawn(file: &Path, port: u16, args: &[&str], timeout: Duration) -> anyhow::Result<Up> {
        let log = file.with_extension("log");
        let out = File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
        let err = out.try_clone()?;
        let child = Command::new(crate::exe::hitl_flow()?)
            .arg("up")
            .arg(file)
            .args(args)
            .args(["--port", &port.to_string()])
            .args(["--timeout", &format!("{:.0}", timeout.as_secs_f64())])
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .context("cannot start `hitl-flow up`")?;
        Ok(Up { child, log })
    }

    /// Whether `up` has exited (and how).
    pub fn exited(&mut self) -> anyhow::Result<Option<std::process::ExitStatus>> {
        Ok(self.child.try_wait()?)
    }

    /// Waits for `up` to end, at most `timeout`; an error (with the log's end) unless it ended
    /// cleanly.
    pub fn wait(&mut self, timeout: Duration) -> anyhow::Result<()> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait()? {
                anyhow::ensure!(
                    status.success(),
                    "the flow failed ({status}); the end of {}:\n{}",
                    self.log.display(),
                    self.tail()
                );
                return Ok(());
            }
            anyhow::ensure!(
                Instant::now() < deadline,
                "the flow did not end within {timeout:?}; the end of {}:\n{}",
                self.log.display(),
                self.tail()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The pid `up` reported for `operator` ("started 'x' (pid N)"), waiting at most `timeout`.
    pub fn pid_of(&mut self, operator: &str, timeout: Duration) -> anyhow::Result<u32> {
        let needle = format!("started '{operator}' (pid ");
        let deadline = Instant::now() + timeout;
        loop {
            let text = std::fs::read_to_string(&self.log).unwrap_or_default();
            let pid = text.lines().find_map(|line| {
                let (_, rest) = line.split_once(needle.as_str())?;
                rest.split(')').next()?.parse().ok()
            });
            if let Some(pid) = pid {
                return Ok(pid);
            }
            anyhow::ensure!(
                Instant::now() < deadline && self.exited()?.is_none(),
                "`up` did not report starting '{operator}'; the end of its log:\n{}",
                self.tail()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// The flow's whole log so far.
    pub fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The last lines of the flow's log.
    pub fn tail(&self) -> String {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        lines[lines.len().saturating_sub(30)..].join("\n")
    }
}

impl Drop for Up {
    fn drop(&mut self) {
        // Only if it is still running (an error on our side): its operators follow it, they
        // have its death as their SIGTERM.
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Gives every thread of process `pid` the real-time FIFO policy at `priority` (`chrt`).
pub fn real_time(pid: u32, priority: u8) -> anyhow::Result<()> {
    let status = Command::new("chrt")
        .args(["-a", "-f", "-p", &priority.to_string(), &pid.to_string()])
        .status()
        .context("cannot run chrt")?;
    anyhow::ensure!(
        status.success(),
        "chrt -a -f -p {priority} {pid} failed ({status})"
    );
    Ok(())
}

/// Waits until the probe's report exists (it is written whole, then renamed into place) and
/// reads it; fails early if `up` ends without one.
pub fn wait_report<T: DeserializeOwned>(
    up: &mut Up,
    path: &Path,
    timeout: Duration,
) -> anyhow::Result<T> {
    let deadline = Instant::now() + timeout;
    while !path.exists() {
        if let Some(status) = up.exited()? {
            anyhow::bail!(
                "the flow ended ({status}) before the probe reported; the end of its log:\n{}",
                up.tail()
            );
        }
        anyhow::ensure!(
            Instant::now() < deadline,
            "no report within {timeout:?}; the end of the flow's log:\n{}",
            up.tail()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("bad report in {}", path.display()))
}

/// Writes a report so that a reader never sees half of it.
pub fn write_report(path: &Path, report: &impl serde::Serialize) -> anyhow::Result<()> {
    let partial = path.with_extension("partial");
    std::fs::write(&partial, serde_json::to_vec(report)?)
        .with_context(|| format!("cannot write {}", partial.display()))?;
    std::fs::rename(&partial, path).with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_naming_files_become_absolute() {
        let base = std::env::temp_dir();
        let dir = base.join(format!("hitl-flow-bench-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("world.yaml"), "").unwrap();
        let params = json!({ "world": "world.yaml", "spawn_set": "eval", "seed": 7, "list": ["world.yaml"] });
        let out = absolute(&params, &dir);
        let world = std::fs::canonicalize(dir.join("world.yaml")).unwrap();
        assert_eq!(out["world"], json!(world.display().to_string()));
        assert_eq!(out["list"][0], out["world"]);
        assert_eq!(out["spawn_set"], "eval");
        assert_eq!(out["seed"], 7);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
