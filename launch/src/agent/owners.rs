//! Who owns which flow, as this agent sees it now: every owner token
//! (`hitl/<flow>/@up/<owner>`) on the network, kept up to date by one liveliness subscriber
//! declared when the agent starts. A start is judged against it the moment it arrives, with no
//! query and no waiting: the `up` declares its token on the session it sends the request on,
//! and Zenoh delivers a session's declarations (control priority) before a request it sends
//! after them (data priority) over the same links, so the owner's token is here before its
//! request is.

use std::{
    collections::{BTreeMap, BTreeSet},
    sync::{Arc, Mutex},
};

use zenoh::{liveliness::LivelinessToken, pubsub::Subscriber, sample::SampleKind, Session};

use hitl_sdk::keys;

/// The owner tokens seen, by flow.
pub(crate) struct Owners {
    seen: Arc<Mutex<BTreeMap<String, BTreeSet<String>>>>,
    _subscriber: Subscriber<()>,
}

impl Owners {
    /// Follows every flow's owner tokens from now on (and those already declared).
    pub(crate) async fn follow(session: &Session) -> Result<Owners, zenoh::Error> {
        let seen: Arc<Mutex<BTreeMap<String, BTreeSet<String>>>> = Arc::default();
        let map = Arc::clone(&seen);
        let subscriber = session
            .liveliness()
            .declare_subscriber(keys::owners("*"))
            .history(true)
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                let Some((flow, owner)) = parse_owner(key) else {
                    return;
                };
                let mut map = map.lock().unwrap_or_else(|e| e.into_inner());
                let owners = map.entry(flow.to_owned()).or_default();
                match sample.kind() {
                    SampleKind::Put => {
                        owners.insert(owner.to_owned());
                    }
                    SampleKind::Delete => {
                        owners.remove(owner);
                    }
                }
                if owners.is_empty() {
                    map.remove(flow);
                }
            })
            .await?;
        Ok(Owners {
            seen,
            _subscriber: subscriber,
        })
    }

    /// The holders of `flow`'s owner token right now.
    pub(crate) fn of(&self, flow: &str) -> Vec<String> {
        self.seen
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(flow)
            .map(|owners| owners.iter().cloned().collect())
            .unwrap_or_default()
    }
}

/// `hitl/<flow>/@up/<owner>` → `(flow, owner)`.
fn parse_owner(key: &str) -> Option<(&str, &str)> {
    let rest = key.strip_prefix(keys::ROOT)?.strip_prefix('/')?;
    let (flow, owner) = rest.split_once("/@up/")?;
    (!flow.contains('/') && !owner.contains('/')).then_some((flow, owner))
}

/// The token an `up` holds on the session it sends its requests on (see the module's doc).
pub async fn declare_owner(
    session: &Session,
    flow: &str,
    owner: &str,
) -> Result<LivelinessToken, zenoh::Error> {
    session
        .liveliness()
        .declare_token(keys::owner(flow, owner))
        .await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn owner_keys_parse_and_nothing_else_does() {
        assert_eq!(
            parse_owner("hitl/field/@up/gcs-12"),
            Some(("field", "gcs-12"))
        );
        assert_eq!(parse_owner("hitl/field/@alive/sim"), None);
        assert_eq!(parse_owner("hitl/a/b/@up/gcs-12"), None);
        assert_eq!(parse_owner("other/field/@up/gcs-12"), None);
    }
}
