//! The wire between a ground station's `up` and a companion computer's agent: the [`protocol`]
//! both speak, the files that travel with an operator ([`ship`]), and `up`'s side of it
//! ([`Remote`]: start, follow and stop an operator on an agent).

mod client;
pub mod protocol;
pub mod ship;

pub(crate) use client::follow;
pub use client::{check_on, remote_operator, wait_alive, Remote, Remotes};
