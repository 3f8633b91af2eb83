//! Whether a start request comes from the flow's owner, decided the moment it arrives: in a
//! secured agent its proof (the sender's certificate and signature, [`crate::security::proof`])
//! must name a ground station this agent serves; in every agent its owner must hold the flow's
//! owner token, alone ([`Owners`]), and its nonce must be new. A stop is judged the same way,
//! and on a secured agent only the ground station that started the flow may send it. Each
//! refusal is one line.

use std::{
    collections::{BTreeSet, VecDeque},
    path::PathBuf,
};

use hitl_sdk::keys;

use super::owners::Owners;
use crate::{
    remote::protocol::{StartRequest, StopRequest},
    security::proof::{self, Proof},
};

/// How many nonces of accepted requests are kept to refuse their replay.
const NONCES_KEPT: usize = 1024;

/// A secured agent's lab CA and the ground stations it serves.
#[derive(Debug, Clone)]
pub(crate) struct Grounds {
    pub ca: PathBuf,
    pub names: Vec<String>,
}

pub(crate) struct Admission {
    grounds: Option<Grounds>,
    owners: Owners,
    nonces: VecDeque<String>,
    seen: BTreeSet<String>,
}

impl Admission {
    pub(crate) fn new(grounds: Option<Grounds>, owners: Owners) -> Admission {
        Admission {
            grounds,
            owners,
            nonces: VecDeque::new(),
            seen: BTreeSet::new(),
        }
    }

    /// `Ok` with who sent `request` (for the agent's log) and, on a secured agent, its ground
    /// station; or the refusal. `payload` is the request's bytes as received, `attachment` its
    /// proof.
    pub(crate) fn admit(
        &mut self,
        agent: &str,
        request: &StartRequest,
        payload: &[u8],
        attachment: Option<&[u8]>,
    ) -> Result<(String, Option<String>), String> {
        let flow = &request.flow;
        let refuse = |why: String| format!("agent '{agent}' refuses to start flow '{flow}': {why}");
        let ground = self
            .ground(keys::AGENT_START, agent, payload, attachment)
            .map_err(refuse)?;
        let sender = match &ground {
            None => format!("`up` {}", request.owner),
            Some(name) => format!("`up` {} of ground station '{name}'", request.owner),
        };
        if self.seen.contains(&request.nonce) {
            return Err(refuse(
                "this very request was received before: a replay is never obeyed".into(),
            ));
        }
        let owners = self.owners.of(flow);
        if !owners.contains(&request.owner) {
            return Err(refuse(format!(
                "{sender} does not own it ({}); only the `up` that holds the flow's owner token \
                 may start its operators",
                if owners.is_empty() {
                    "nobody holds its owner token".to_owned()
                } else {
                    format!("its owner: {}", owners.join(", "))
                }
            )));
        }
        if owners.len() > 1 {
            return Err(refuse(format!(
                "it has several owners ({}); stop all but one",
                owners.join(", ")
            )));
        }
        self.remember(&request.nonce);
        Ok((sender, ground))
    }

    /// Whether a stop of a flow started by `started_by` (its ground station, on a secured
    /// agent) holds: signed by that same ground station, and new.
    pub(crate) fn admit_stop(
        &mut self,
        agent: &str,
        request: &StopRequest,
        started_by: Option<&str>,
        payload: &[u8],
        attachment: Option<&[u8]>,
    ) -> Result<(), String> {
        let flow = &request.flow;
        let refuse = |why: String| format!("agent '{agent}' refuses to stop flow '{flow}': {why}");
        let ground = self
            .ground(keys::AGENT_STOP, agent, payload, attachment)
            .map_err(refuse)?;
        if ground.as_deref() != started_by {
            return Err(refuse(format!(
                "it comes from '{}', and the flow was started by ground station '{}'",
                ground.unwrap_or_default(),
                started_by.unwrap_or_default()
            )));
        }
        if self.seen.contains(&request.nonce) {
            return Err(refuse(
                "this very request was received before: a replay is never obeyed".into(),
            ));
        }
        self.remember(&request.nonce);
        Ok(())
    }

    /// On a secured agent, the ground station whose proof `attachment` is for a `verb`
    /// request `payload` to `agent`; `None` on a plain one. The error says why not, for a
    /// refusal line.
    fn ground(
        &self,
        verb: &str,
        agent: &str,
        payload: &[u8],
        attachment: Option<&[u8]>,
    ) -> Result<Option<String>, String> {
        let Some(grounds) = &self.grounds else {
            return Ok(None);
        };
        let Some(proof) = attachment.and_then(|a| serde_json::from_slice::<Proof>(a).ok()) else {
            return Err(
                "the request carries no proof of who sent it, and this agent is secured \
                        (an `up` without --tls?)"
                    .into(),
            );
        };
        let name = proof::verify(&grounds.ca, &proof, verb, agent, payload)
            .map_err(|e| format!("its proof of who sent it does not hold: {e}"))?;
        if !grounds.names.contains(&name) {
            return Err(format!(
                "it comes from '{name}', which is not a ground station of this agent \
                 (--allow-gcs {}); only those may run flows here",
                grounds.names.join(", ")
            ));
        }
        Ok(Some(name))
    }

    fn remember(&mut self, nonce: &str) {
        self.seen.insert(nonce.to_owned());
        self.nonces.push_back(nonce.to_owned());
        if self.nonces.len() > NONCES_KEPT {
            if let Some(old) = self.nonces.pop_front() {
                self.seen.remove(&old);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;
    use crate::remote::protocol::{PROTOCOL, VERSION};

    fn request(flow: &str, owner: &str, nonce: &str) -> StartRequest {
        StartRequest {
            protocol: PROTOCOL,
            version: VERSION.into(),
            flow: flow.into(),
            owner: owner.into(),
            nonce: nonce.into(),
            grace_ms: 1000,
            operators: Vec::new(),
        }
    }

    /// A session alone (no links): it sees its own tokens.
    async fn session() -> zenoh::Session {
        let config = serde_json::json!({
            "mode": "peer",
            "listen": { "endpoints": [] },
            "scouting": { "multicast": { "enabled": false } },
        });
        zenoh::open(hitl_sdk::zenoh_config::to_config(&config).unwrap())
            .await
            .unwrap()
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_plain_agent_obeys_the_token_holder_once_and_nobody_else() {
        let session = session().await;
        let _token = super::super::declare_owner(&session, "f", "gcs-1")
            .await
            .unwrap();
        let owners = Owners::follow(&session).await.unwrap();
        let mut admission = Admission::new(None, owners);
        let mut admit = |request: &StartRequest| admission.admit("drone1", request, b"", None);

        assert_eq!(
            admit(&request("f", "gcs-1", "a")).unwrap(),
            ("`up` gcs-1".to_owned(), None)
        );
        let replay = admit(&request("f", "gcs-1", "a")).unwrap_err();
        assert!(replay.contains("a replay is never obeyed"), "{replay}");
        let other = admit(&request("f", "gcs-2", "b")).unwrap_err();
        assert!(
            other.contains("`up` gcs-2 does not own it (its owner: gcs-1)"),
            "{other}"
        );
        let unclaimed = admit(&request("g", "gcs-1", "c")).unwrap_err();
        assert!(
            unclaimed.contains("nobody holds its owner token"),
            "{unclaimed}"
        );

        let stop = StopRequest {
            protocol: PROTOCOL,
            flow: "f".into(),
            owner: "gcs-1".into(),
            operator: None,
            nonce: "s".into(),
        };
        admission
            .admit_stop("drone1", &stop, None, b"", None)
            .unwrap();
        let replay = admission
            .admit_stop("drone1", &stop, None, b"", None)
            .unwrap_err();
        assert!(replay.contains("refuses to stop flow 'f'"), "{replay}");
        let mut admit = |request: &StartRequest| admission.admit("drone1", request, b"", None);

        let _second = super::super::declare_owner(&session, "f", "gcs-2")
            .await
            .unwrap();
        let several = admit(&request("f", "gcs-1", "d")).unwrap_err();
        assert!(
            several.contains("several owners (gcs-1, gcs-2)"),
            "{several}"
        );
        session.close().await.unwrap();
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_secured_agent_wants_a_proof_first() {
        let session = session().await;
        let _token = super::super::declare_owner(&session, "f", "gcs-1")
            .await
            .unwrap();
        let owners = Owners::follow(&session).await.unwrap();
        let grounds = Grounds {
            ca: PathBuf::from("/nonexistent/ca.pem"),
            names: vec!["gcs".into()],
        };
        let mut admission = Admission::new(Some(grounds), owners);
        let unsigned = admission
            .admit("drone1", &request("f", "gcs-1", "a"), b"{}", None)
            .unwrap_err();
        assert!(unsigned.contains("carries no proof"), "{unsigned}");
        let garbage = admission
            .admit(
                "drone1",
                &request("f", "gcs-1", "a"),
                b"{}",
                Some(b"not json"),
            )
            .unwrap_err();
        assert!(garbage.contains("carries no proof"), "{garbage}");
        let stop = StopRequest {
            protocol: PROTOCOL,
            flow: "f".into(),
            owner: "gcs-1".into(),
            operator: None,
            nonce: "s".into(),
        };
        let unsigned = admission
            .admit_stop("drone1", &stop, Some("gcs"), b"{}", None)
            .unwrap_err();
        assert!(
            unsigned.contains("refuses to stop flow 'f': the request carries no proof"),
            "{unsigned}"
        );
        session.close().await.unwrap();
    }
}
