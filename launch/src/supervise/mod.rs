//! Local processes: one per operator, its log lines prefixed and kept in a file, its restart
//! policy, its stop in order. Both `up` (on the ground station) and the agent (on a companion
//! computer) supervise with this one module.

pub mod events;
mod interrupt;
mod log_files;
mod logs;
mod process;
mod restart;
mod supervisor;

pub use events::{Events, FlowEvent};
pub use interrupt::Interrupts;
pub use log_files::{default_root as default_log_root, LogFiles, LOG_DIR_VAR};
pub use logs::{Logs, LAUNCHER};
pub use restart::{decide, Decision};
pub(crate) use supervisor::{supervise, Ended, Event, Pids};
