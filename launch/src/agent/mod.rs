//! The companion-computer agent (`hitl-flow agent --name NAME`, DESIGN §10): one long-running
//! process per machine that runs the operators a flow places there, on request of the GCS's
//! `up` that owns the flow, with the launcher's own supervisor. Found by name over Zenoh
//! ([`hitl_sdk::keys::agent`]); speaks [`crate::remote::protocol`].

mod admit;
pub mod allow;
pub mod config;
mod flow;
mod owners;
mod place;
mod serve;

pub use allow::{AllowError, Allowed};
pub use owners::declare_owner;
pub use place::{place, Site};
pub use serve::{serve, AgentError, AgentOptions};
