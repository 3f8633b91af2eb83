//! Logs that outlive the terminal: every run of `up` writes each operator's lines, and its own,
//! to files on the machine it ran on — `<root>/<flow>/<run>/<operator>.log`, each line stamped
//! with its UTC time — and points `<root>/<flow>/latest` at the newest run. Nobody watches a
//! terminal on a drone, and after a crash the logs are what is left. `hitl-flow logs` reads them.

use std::{
    collections::BTreeMap,
    fs::File,
    io::{LineWriter, Write},
    path::{Path, PathBuf},
    sync::Mutex,
    time::SystemTime,
};

/// The environment variable that moves the log root.
pub const LOG_DIR_VAR: &str = "HITL_LOG_DIR";

/// Where logs go unless told: `$HITL_LOG_DIR`, else `$XDG_STATE_HOME/hitl-flow/logs`, else
/// `~/.local/state/hitl-flow/logs` (the XDG default), else the temporary directory.
pub fn default_root() -> PathBuf {
    let var = |name: &str| {
        std::env::var_os(name)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(dir) = var(LOG_DIR_VAR) {
        return dir;
    }
    let state = var("XDG_STATE_HOME")
        .or_else(|| var("HOME").map(|home| home.join(".local/state")))
        .unwrap_or_else(std::env::temp_dir);
    state.join("hitl-flow/logs")
}

/// One run's log files, opened as lines arrive.
#[derive(Debug)]
pub struct LogFiles {
    dir: PathBuf,
    files: Mutex<BTreeMap<String, LineWriter<File>>>,
    /// Set after the first failed write, which is reported once on stdout.
    failed: Mutex<bool>,
}

impl LogFiles {
    /// A new run directory for `flow` under `root`, and `latest` pointing at it.
    pub fn create(root: &Path, flow: &str) -> std::io::Result<LogFiles> {
        // 2026-12-15T01-40-29.123Z-4242: sorts by time, unique per process, no ':' for tools
        // that take it for a separator.
        let stamp = humantime::format_rfc3339_millis(SystemTime::now())
            .to_string()
            .replace(':', "-");
        let run = format!("{stamp}-{}", std::process::id());
        let flow_dir = root.join(flow);
        let dir = flow_dir.join(&run);
        std::fs::create_dir_all(&dir)?;
        // Replaced atomically: a reader sees the old run or the new one, never neither.
        let link = flow_dir.join("latest");
        let staged = flow_dir.join(format!(".latest-{}", std::process::id()));
        let _ = std::fs::remove_file(&staged);
        std::os::unix::fs::symlink(&run, &staged)?;
        std::fs::rename(&staged, &link)?;
        Ok(LogFiles {
            dir,
            files: Mutex::default(),
            failed: Mutex::new(false),
        })
    }

    /// The run's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Appends `line` to `<name>.log`, stamped now.
    pub fn write(&self, name: &str, line: &str) {
        let stamp = humantime::format_rfc3339_millis(SystemTime::now());
        let mut files = self.files.lock().unwrap_or_else(|e| e.into_inner());
        let result = match files.get_mut(name) {
            Some(file) => writeln!(file, "{stamp} {line}"),
            // `drone1/sim`: a remote operator's copy, in the agent's own directory.
            None => std::fs::create_dir_all(self.dir.join(name).parent().unwrap_or(&self.dir))
                .and_then(|()| {
                    File::options()
                        .create(true)
                        .append(true)
                        .open(self.dir.join(format!("{name}.log")))
                })
                .and_then(|file| {
                    let file = files
                        .entry(name.to_owned())
                        .or_insert(LineWriter::new(file));
                    writeln!(file, "{stamp} {line}")
                }),
        };
        if let Err(error) = result {
            let mut failed = self.failed.lock().unwrap_or_else(|e| e.into_inner());
            if !*failed {
                *failed = true;
                eprintln!(
                    "hitl-flow | cannot write the log files in {}: {error} (the terminal still \
                     shows everything)",
                    self.dir.display()
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    #[test]
    fn each_name_gets_its_file_and_latest_points_at_the_run() {
        let root = std::env::temp_dir().join(format!("hitl-logs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let files = LogFiles::create(&root, "flow").unwrap();
        files.write("sink", "first");
        files.write("hitl-flow", "started");
        files.write("sink", "second");
        let sink = std::fs::read_to_string(files.dir().join("sink.log")).unwrap();
        let lines: Vec<&str> = sink.lines().collect();
        assert_eq!(lines.len(), 2);
        assert!(lines[0].ends_with(" first") && lines[1].ends_with(" second"));
        assert!(
            lines[0].starts_with("20") && lines[0].contains('T'),
            "{}",
            lines[0]
        );
        let latest = std::fs::canonicalize(root.join("flow/latest")).unwrap();
        assert_eq!(latest, std::fs::canonicalize(files.dir()).unwrap());
        // A second run moves `latest`.
        let again = LogFiles::create(&root, "flow").unwrap();
        let latest = std::fs::canonicalize(root.join("flow/latest")).unwrap();
        assert_eq!(latest, std::fs::canonicalize(again.dir()).unwrap());
        let _ = std::fs::remove_dir_all(&root);
    }
}
