//! The PyFlyt engine: a third-party quadrotor simulator (PyFlyt on pybullet) behind the sim's
//! ports. Only the dynamics and the camera move out; the command gate, the watchdog, the e-stop,
//! episodes, spawn poses, collisions and every message stay the sim's own, so the safety the
//! property tests prove holds for both engines. Two Python processes from the params' `python`
//! (`scripts/setup --with pyflyt` makes `.venv-pyflyt`): one steps PyFlyt (`physics`), one
//! draws the world with pybullet (`camera`), so drawing never holds up a step.

mod camera;
mod physics;
mod process;
mod scripts;

use std::path::{Path, PathBuf};

use schemars::JsonSchema;
use serde::Deserialize;

pub(crate) use camera::CameraWorker;
pub(crate) use physics::Physics;
pub use process::PyflytError;

/// What simulates the vehicle and draws its camera.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Engine {
    /// The sim's own kinematic quadrotor and renderer (no other process).
    #[default]
    Builtin,
    /// PyFlyt's QuadX on pybullet, in processes of the `python` given.
    Pyflyt(PyflytParams),
}

#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PyflytParams {
    /// The interpreter of the environment with PyFlyt and pybullet (relative to the dataflow
    /// file), as `scripts/setup --with pyflyt` makes it: `../.venv-pyflyt/bin/python`.
    pub python: PathBuf,
    /// pybullet's renderer for the camera: `tiny` (its software rasteriser) or `egl` (OpenGL
    /// without a display; where EGL cannot load, one line and `tiny`).
    #[serde(default)]
    pub renderer: Renderer,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Renderer {
    #[default]
    Tiny,
    Egl,
}

impl Renderer {
    fn name(self) -> &'static str {
        match self {
            Renderer::Tiny => "tiny",
            Renderer::Egl => "egl",
        }
    }
}

/// Both processes started and ready (each loads its scene meanwhile, in parallel).
pub(crate) fn start(
    params: &PyflytParams,
    world: &crate::World,
    camera: &crate::CameraParams,
    seed: u64,
) -> Result<(Physics, CameraWorker), PyflytError> {
    let python: &Path = &params.python;
    let scripts = scripts::write()?;
    let mut physics = Physics::start(python, &scripts, world, seed)?;
    let mut camera = CameraWorker::start(python, &scripts, world, camera, params.renderer)?;
    physics.ready()?;
    camera.ready()?;
    // Both have imported their modules: the scripts are no longer needed on disk.
    drop(scripts);
    Ok((physics, camera))
}
