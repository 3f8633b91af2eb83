//! What can go wrong with a worker process, each with what to do about it.

use std::{path::PathBuf, time::Duration};

#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    #[error("cannot start {what} with {python}: {source}; {setup}")]
    Spawn {
        what: String,
        python: PathBuf,
        setup: String,
        source: std::io::Error,
    },
    #[error("{what} ({python}) {message}; {setup}")]
    Missing {
        what: String,
        python: PathBuf,
        message: String,
        setup: String,
    },
    #[error("cannot write {what}'s scripts to a temporary directory: {source}")]
    Scripts {
        what: String,
        source: std::io::Error,
    },
    #[error("{what} ended ({status}); anything it said is in the log above")]
    Ended { what: String, status: String },
    #[error("{what} did not answer within {after:?}, so it was killed: {hang}")]
    Hung {
        what: String,
        after: Duration,
        hang: String,
    },
    #[error("{what} refused a request: {message}")]
    Refused { what: String, message: String },
    #[error("{what} answered what is not its protocol: {message}")]
    Protocol { what: String, message: String },
}
