//! The engine's Python side, built into the binary (as the rest of the sim) and written to a
//! temporary directory when a flow starts it: an installed `hitl-flow` needs no source tree.

use std::path::{Path, PathBuf};

use super::PyflytError;

const FILES: [(&str, &str); 5] = [
    ("worker.py", include_str!("../../pyflyt/worker.py")),
    ("physics.py", include_str!("../../pyflyt/physics.py")),
    ("camera.py", include_str!("../../pyflyt/camera.py")),
    ("scene.py", include_str!("../../pyflyt/scene.py")),
    ("quiet.py", include_str!("../../pyflyt/quiet.py")),
];

/// The scripts on disk for as long as this lives.
pub(crate) struct Scripts {
    dir: tempfile::TempDir,
}

impl Scripts {
    pub(crate) fn write() -> Result<Scripts, PyflytError> {
        let dir = tempfile::Builder::new()
            .prefix("hitl-sim-pyflyt-")
            .tempdir()
            .map_err(PyflytError::Scripts)?;
        for (name, text) in FILES {
            std::fs::write(dir.path().join(name), text).map_err(PyflytError::Scripts)?;
        }
        Ok(Scripts { dir })
    }

    pub(crate) fn worker(&self) -> PathBuf {
        self.path().join("worker.py")
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}
