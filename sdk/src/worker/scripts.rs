//! A worker's scripts, built into the operator's binary (`include_str!`) and written to a private
//! temporary directory when it starts: an installed `hitl-flow` needs no source tree. The SDK's
//! own `hitl_worker.py`, the Python half of the protocol, is written beside them.

use std::path::{Path, PathBuf};

use super::WorkerError;

/// The Python half of the protocol, which every worker script imports first.
const HITL_WORKER: (&str, &str) = (
    "hitl_worker.py",
    include_str!("../../python/hitl_worker.py"),
);

/// The scripts on disk for as long as this lives.
pub struct Scripts {
    dir: tempfile::TempDir,
}

impl Scripts {
    /// Writes `files` (name, text) and `hitl_worker.py` to a new directory named after `prefix`;
    /// `what` names the worker in the error.
    pub fn write(what: &str, prefix: &str, files: &[(&str, &str)]) -> Result<Scripts, WorkerError> {
        let failed = |source| WorkerError::Scripts {
            what: what.to_owned(),
            source,
        };
        let dir = tempfile::Builder::new()
            .prefix(prefix)
            .tempdir()
            .map_err(failed)?;
        for (name, text) in files.iter().chain([&HITL_WORKER]) {
            std::fs::write(dir.path().join(name), text).map_err(failed)?;
        }
        Ok(Scripts { dir })
    }

    /// Where the script named `name` is.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir().join(name)
    }

    fn dir(&self) -> &Path {
        self.dir.path()
    }
}
