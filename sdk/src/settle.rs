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
//! not waited for again; one that answered is not asked again (its link has settled for good).

use std::{
    collections::HashSet,
    sync::Mutex,
    time::{Duration, Instant},
};

use zenoh::{
    qos::Priority,
    query::{ConsolidationMode, QueryTarget},
    Session, Wait,
};

/// Longest wait for the peers' replies before an input subscribes. Linked peers answer within a
/// round trip (milliseconds even on a loaded machine); the bound only matters for a peer
/// without the admin space.
pub const SETTLE_TIMEOUT: Duration = Duration::from_secs(2);

/// Rounds of queries at most: a peer whose link is microseconds old may not be routed to yet.
const ROUNDS: usize = 3;

/// Pause between rounds.
const RETRY: Duration = Duration::from_millis(5);

/// The peers of one session that answered (their blind window towards us is closed for good: a
/// peer that restarts comes back under a new zid) or never will (no admin space). Shared by all
/// the event loops of a [`crate::Node`], so a recorder's sixteen inputs cost one round trip.
#[derive(Debug, Default)]
pub(crate) struct Settle {
    known: Mutex<Known>,
}

#[derive(Debug, Default)]
struct Known {
    answered: HashSet<String>,
    silent: HashSet<String>,
}

impl Settle {
    /// Returns once every peer linked to `session` has answered a query (or was given up).
    pub(crate) fn peers(&self, session: &Session) -> Result<(), zenoh::Error> {
        // Held throughout: two inputs declared at once wait for the same round trip.
        let mut known = self.known.lock().unwrap_or_else(|e| e.into_inner());
        let deadline = Instant::now() + SETTLE_TIMEOUT;
        for _ in 0..ROUNDS {
            let pending: Vec<String> = session
                .info()
                .peers_zid()
                .wait()
                .map(|zid| zid.to_string())
                .filter(|zid| !known.answered.contains(zid) && !known.silent.contains(zid))
                .collect();
            let remaining = deadline.saturating_duration_since(Instant::now());
            if pending.is_empty() {
                return Ok(());
            }
            if remaining.is_zero() {
                break;
            }
            let queries = pending
                .iter()
                .map(|zid| {
                    session
                        .get(format!("@/{zid}/peer"))
                        .target(QueryTarget::All)
                        .consolidation(ConsolidationMode::None)
                        // The reply travels at this priority: it must not overtake what the
                        // peer sent before it (SDK outputs use Data or higher).
                        .priority(Priority::Data)
                        .timeout(remaining)
                        .wait()
                })
                .collect::<Result<Vec<_>, _>>()?;
            for (zid, replies) in pending.iter().zip(queries) {
                while let Ok(reply) = replies.recv() {
                    if reply.result().is_ok() {
                        known.answered.insert(zid.clone());
                    }
                }
            }
            if pending.iter().any(|zid| !known.answered.contains(zid)) {
                std::thread::sleep(RETRY);
            }
        }
        let silent: Vec<String> = session
            .info()
            .peers_zid()
            .wait()
            .map(|zid| zid.to_string())
            .filter(|zid| !known.answered.contains(zid))
            .collect();
        if !silent.is_empty() {
            tracing::debug!(
                "peers {silent:?} did not answer the settle query; not waited for again"
            );
        }
        known.silent.extend(silent);
        Ok(())
    }
}
