//! What can go wrong with the PyFlyt engine's processes, each with what to do about it.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PyflytError {
    #[error(
        "cannot start the PyFlyt {role} process with {python}: {source}; make its environment \
         with `scripts/setup --with pyflyt` (or point `engine.pyflyt.python` at one)"
    )]
    Spawn {
        role: &'static str,
        python: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "the PyFlyt {role} process ({python}) {message}; install it with `scripts/setup --with \
         pyflyt`"
    )]
    Missing {
        role: &'static str,
        python: PathBuf,
        message: String,
    },
    #[error("cannot write the PyFlyt engine's scripts to a temporary directory: {0}")]
    Scripts(#[source] std::io::Error),
    #[error("the PyFlyt {role} process ended ({status}); anything it said is in the log above")]
    Ended { role: &'static str, status: String },
    #[error(
        "the PyFlyt {role} process did not answer within {after:?}, so it was killed: an engine \
         that hangs would stop the sim's watchdog and e-stop"
    )]
    Hung {
        role: &'static str,
        after: std::time::Duration,
    },
    #[error("the PyFlyt {role} process refused a request: {message}")]
    Refused { role: &'static str, message: String },
    #[error("the PyFlyt {role} process answered what is not its protocol: {message}")]
    Protocol { role: &'static str, message: String },
}
