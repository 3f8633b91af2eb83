//! A PyFlyt process as an SDK worker: which script, and the words its errors use.

use std::{path::Path, time::Duration};

use hitl_sdk::worker::{Scripts, WorkerError, WorkerSpec};

/// What can go wrong with the engine's processes, each with what to do about it.
pub type PyflytError = WorkerError;

/// How long an engine may take to start: PyFlyt compiles its controllers on its first step.
pub(crate) const START_DEADLINE: Duration = Duration::from_secs(120);

/// `python worker.py role`, for `role` physics or camera.
pub(crate) fn spec(python: &Path, scripts: &Scripts, role: &str) -> WorkerSpec {
    WorkerSpec {
        what: format!("the PyFlyt {role} process"),
        python: python.to_owned(),
        script: scripts.path("worker.py"),
        args: vec![role.to_owned()],
        setup: "make its environment with `scripts/setup --with pyflyt` (or point \
                `engine.pyflyt.python` at one)"
            .into(),
        hang: "an engine that hangs would stop the sim's watchdog and e-stop".into(),
    }
}
