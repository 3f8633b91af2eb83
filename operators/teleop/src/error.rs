//! What stops teleop (returned through `NodeError::operator`, sources kept). A mapping file's
//! errors are [`MappingError`](crate::MappingError) and the terminal's
//! [`TerminalError`](crate::terminal::TerminalError); params errors are the SDK's.

use std::io;

use crate::terminal::TerminalError;

#[derive(Debug, thiserror::Error)]
pub enum TeleopError {
    #[error(transparent)]
    Terminal(#[from] TerminalError),
    #[error("cannot start the {what} reader thread: {source}")]
    Thread {
        what: &'static str,
        #[source]
        source: io::Error,
    },
    #[error("device: gamepad: {why}. `device: keyboard` flies with the terminal keyboard")]
    NoGamepad { why: String },
    #[error(
        "device: auto found no gamepad ({why}) and no terminal for the keyboard ({}). Connect a \
         gamepad, or start `hitl-flow up` from a terminal",
        .terminal.why()
    )]
    NothingToFly {
        why: String,
        #[source]
        terminal: TerminalError,
    },
    #[error("reading the keyboard: {0}")]
    ReadKeys(#[source] io::Error),
    #[error("Ctrl-C: cannot ask the launcher to stop the flow: {0}")]
    Interrupt(#[source] io::Error),
}
