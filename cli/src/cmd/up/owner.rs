//! One flow, one owner: before it starts anything, `up` claims the flow's name on the network
//! (a liveliness token `hitl/<flow>/@up/<host>-<pid>`) and refuses to go on when someone else
//! holds it — another `up` of the same flow, or operators of it still alive. Two flows of one
//! name would otherwise mix their messages, and two ground stations could both command one
//! vehicle.
//!
//! The claim is made first and checked second, so of two `up`s started at the same instant
//! neither misses the other: at worst both refuse, which is the safe way to be wrong.

use std::time::Duration;

use hitl_launch::security::Secured;
use hitl_sdk::keys;
use zenoh::{liveliness::LivelinessToken, Session, Wait};

use super::super::PortArg;

/// How long the network may take to answer who holds the flow (the local router answers at
/// once; the bound is for routers further away).
const ASK_TIMEOUT: Duration = Duration::from_secs(2);

/// The flow's name, held for as long as this lives.
pub struct Claim {
    /// `<host>-<pid>`, the token's last chunk: who agents obey for this flow.
    pub id: String,
    _token: LivelinessToken,
    _session: Session,
}

/// Claims `flow`, or explains who holds it and what to do. `across`: the flow spans machines,
/// and the token is held by a peer that listens on every interface, so any other machine's
/// `up` or agent sees it directly (peers do not pass on what others declared).
pub fn claim(
    flow: &str,
    port: PortArg,
    across: bool,
    security: Option<&Secured>,
) -> anyhow::Result<Claim> {
    let session = if across {
        let mut config = hitl_sdk::zenoh_config::peer(port.port);
        hitl_launch::agent::config::across_machines(&mut config);
        if let Some(security) = security {
            security.apply(&mut config)?;
        }
        let config =
            hitl_sdk::zenoh_config::to_config(&config).map_err(|e| anyhow::anyhow!("{e}"))?;
        zenoh::open(config)
            .wait()
            .map_err(|e| anyhow::anyhow!("cannot join the network to claim flow '{flow}': {e}"))?
    } else {
        super::super::tool_session(port, security.map(|s| &s.identity))?
    };
    let me = format!("{}-{}", hitl_launch::host::hostname(), std::process::id());
    let token = session
        .liveliness()
        .declare_token(keys::owner(flow, &me))
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot claim flow '{flow}': {e}"))?;
    let others: Vec<String> = holders(&session, &keys::owners(flow))?
        .into_iter()
        .filter(|owner| *owner != me)
        .collect();
    let operators = holders(&session, &keys::all_alive(flow))?;
    if others.is_empty() && operators.is_empty() {
        return Ok(Claim {
            id: me,
            _token: token,
            _session: session,
        });
    }
    let owner = match others.first().map(|o| o.rsplit_once('-')) {
        Some(Some((host, pid))) => format!("`hitl-flow up` on host '{host}', pid {pid}"),
        Some(None) => format!("`hitl-flow up` '{}'", others.join("', '")),
        None => "operators left running by an earlier `up`".to_owned(),
    };
    let alive = if operators.is_empty() {
        String::new()
    } else {
        format!(" (operators alive: {})", operators.join(", "))
    };
    anyhow::bail!(
        "flow '{flow}' is already running: {owner}{alive}. One flow has one owner: stop that one \
         first (Ctrl-C in its terminal), or give this file another `name:` to run both"
    )
}

/// The last chunk of every liveliness token on `key` (owners, or operator names).
fn holders(session: &Session, key: &str) -> anyhow::Result<Vec<String>> {
    let replies = session
        .liveliness()
        .get(key)
        .timeout(ASK_TIMEOUT)
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot ask who runs {key}: {e}"))?;
    let mut found = Vec::new();
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            if let Some(last) = sample.key_expr().as_str().rsplit('/').next() {
                found.push(last.to_owned());
            }
        }
    }
    found.sort();
    found.dedup();
    Ok(found)
}
