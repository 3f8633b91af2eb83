//! Before an input subscribes: one query round trip with every peer this session is linked to,
//! so that no peer is still sending it messages "blindly".
//!
//! Why: when two Zenoh 1.10 peers link, each one, until the other's `DeclareFinal` for the
//! link's initial interest arrives, sends it *every* sample it publishes, subscribed or not
//! (`zenoh/src/net/routing/hat/peer/pubsub.rs`, `compute_data_route`: faces whose initial
//! interest is not finalized). After the final it sends only what the other declared. An
//! operator that declares a subscriber a moment after such a link formed (its own final went
//! first) receives a few of these blind samples, then nothing until its declaration reaches the
//! producer, then everything: the recorder saw `3 messages missing before seq 12`.
//!
//! The round trip closes that window. The query leaves after this session's final on every link
//! (finals go at Zenoh's control priority, ahead of any query), so a peer's reply means it has
//! taken in the final and stopped sending blindly; what it sent blindly went out before the
//! reply, at a priority no lower (the reply carries the query's `Data` priority, the lowest any
//! SDK output uses), so it has arrived — and been dropped, nobody subscribing yet — by the time
//! the reply does. Only then is the subscriber declared: from its first message on, nothing is
//! skipped. A peer linking later gets the declaration with the link itself, before any final.
//!
//! The peer answering is Zenoh's own admin space (`@/<zid>/peer`), which
//! [`crate::zenoh_config::peer`] enables, so Python operators and tools answer as well. A peer
//! that does not answer within [`SETTLE_TIMEOUT`] (a configuration without the admin space) is
//! not waited for again.

use std::{
    collections::HashSet,
    time::{Duration, Instant},
};

use zenoh::{
    qos::Priority,
    query::{ConsolidationMode, QueryTarget},
    Session, Wait,
};

/// Longest wait for the peers' replies before an input subscribes. Linked peers answer within a
/// round trip (a few ms even on a loaded machine); the bound only matters for a peer without
/// the admin space.
pub const SETTLE_TIMEOUT: Duration = Duration::from_secs(2);

/// Pause between rounds while some peer has not answered yet (its admin queryable may not have
/// been declared to us yet: the link is that new).
const RETRY: Duration = Duration::from_millis(5);

/// Peers that never answered: not waited for again by this event loop.
#[derive(Debug, Default)]
pub(crate) struct Settle {
    silent: HashSet<String>,
}

impl Settle {
    /// Returns once every peer linked to `session` has answered a query (or was given up).
    pub(crate) fn peers(&mut self, session: &Session) -> Result<(), zenoh::Error> {
        let deadline = Instant::now() + SETTLE_TIMEOUT;
        let mut answered = HashSet::new();
        loop {
            let pending: Vec<String> = session
                .info()
                .peers_zid()
                .wait()
                .map(|zid| zid.to_string())
                .filter(|zid| !answered.contains(zid) && !self.silent.contains(zid))
                .collect();
            if pending.is_empty() {
                return Ok(());
            }
            let now = Instant::now();
            if now >= deadline {
                tracing::debug!(
                    "peers {pending:?} did not answer the settle query; not waited for again"
                );
                self.silent.extend(pending);
                return Ok(());
            }
            let replies = session
                .get("@/*/peer")
                .target(QueryTarget::All)
                .consolidation(ConsolidationMode::None)
                // The reply travels at this priority: it must not overtake what the peer sent
                // before it (SDK outputs use Data or higher).
                .priority(Priority::Data)
                .timeout(deadline - now)
                .wait()?;
            while let Ok(reply) = replies.recv() {
                if let Ok(sample) = reply.result() {
                    if let Some(zid) = sample.key_expr().as_str().split('/').nth(1) {
                        answered.insert(zid.to_owned());
                    }
                }
            }
            if !pending.iter().all(|zid| answered.contains(zid)) {
                std::thread::sleep(RETRY.min(deadline.saturating_duration_since(Instant::now())));
            }
        }
    }
}
