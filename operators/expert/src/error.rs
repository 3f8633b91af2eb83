//! What can go wrong in the expert, as one type. A running expert returns it through
//! `NodeError::operator`, so the cause's chain reaches the log.

#[derive(Debug, thiserror::Error)]
pub enum ExpertError {
    /// A noise level `check` should have refused (`field` is the param).
    #[error("param '{field}': not a noise level: {source}")]
    Noise {
        field: &'static str,
        source: rand_distr::NormalError,
    },
    /// A gaze noise `check` should have refused.
    #[error("param 'gaze_noise': {0} is not a noise level")]
    GazeNoise(f64),
}
