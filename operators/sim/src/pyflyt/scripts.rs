//! The engine's Python side, built into the binary (as the rest of the sim) and written to a
//! temporary directory when a flow starts it: an installed `hitl-flow` needs no source tree.

use hitl_sdk::worker::Scripts;

use super::PyflytError;

const FILES: [(&str, &str); 4] = [
    ("worker.py", include_str!("../../pyflyt/worker.py")),
    ("physics.py", include_str!("../../pyflyt/physics.py")),
    ("camera.py", include_str!("../../pyflyt/camera.py")),
    ("scene.py", include_str!("../../pyflyt/scene.py")),
];

/// The scripts on disk for as long as the result lives.
pub(crate) fn write() -> Result<Scripts, PyflytError> {
    Scripts::write("the PyFlyt engine", "hitl-sim-pyflyt-", &FILES)
}
