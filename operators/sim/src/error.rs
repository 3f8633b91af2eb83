//! Everything that can go wrong in the sim, as one type: a world file that cannot be read or
//! makes no sense, and the camera thread failing to start or dying. A running sim returns it
//! through `NodeError::operator`, so the cause's chain reaches the log.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("cannot read world file {path}: {source}")]
    ReadWorld {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Not YAML, or not the world's shape; `at` is `:line:column` when the parser knows it.
    #[error("{path}{at}: {source}")]
    ParseWorld {
        path: PathBuf,
        at: String,
        // Boxed: the parser's error is large, and every `Result` of the crate would carry it.
        source: Box<marked_yaml::FromYamlError>,
    },
    /// Well-formed, but a value the sim cannot fly in (`field` is its dotted path).
    #[error("{path}: {field}: {message}")]
    InvalidWorld {
        path: PathBuf,
        field: String,
        message: String,
    },
    #[error("cannot start the camera thread: {0}")]
    CameraThread(#[source] std::io::Error),
    #[error("the camera thread panicked")]
    CameraPanicked,
    #[error(transparent)]
    Pyflyt(#[from] crate::pyflyt::PyflytError),
    #[error("the IMU's noise model: {0}")]
    ImuNoise(#[source] rand_distr::NormalError),
}
