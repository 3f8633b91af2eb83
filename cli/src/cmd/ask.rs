//! One control request to one operator (`hitl/<flow>/@ctl/<operator>/<verb>`): the client call
//! `policy` and `param` share. It waits (within the timeout) for the operator's queryable to
//! match, so a just-started tool or operator is not asked too early, and returns the JSON answer.

use std::time::{Duration, Instant};

use anyhow::Context;
use zenoh::Wait;

/// Asks `verb` of one operator, `target` = `FLOW/OPERATOR`, and returns its JSON answer. `what`
/// names what the operator should be ("a policy operator"), for the error when none answers.
pub fn ask(
    target: &str,
    what: &str,
    verb: &str,
    payload: Option<Vec<u8>>,
    timeout: f64,
    port: &super::RemoteArg,
) -> anyhow::Result<serde_json::Value> {
    let (flow, operator) = target
        .split_once('/')
        .filter(|(f, o)| !f.is_empty() && !o.is_empty() && !o.contains('/'))
        .with_context(|| format!("'{target}' is not FLOW/OPERATOR (e.g. sim-goto-tag/policy)"))?;
    let session = super::remote_session(port)?;
    let key = hitl_sdk::keys::control(flow, operator, verb);
    let timeout = Duration::try_from_secs_f64(timeout).context("--timeout must be positive")?;
    let zerr = |e: zenoh::Error| anyhow::anyhow!("{e}");
    let querier = session
        .declare_querier(&key)
        .timeout(timeout)
        .wait()
        .map_err(zerr)?;
    // A fresh session learns of the flow's queryables a moment after it opens, and an operator
    // just started declares its own a moment after it runs: a query sent before either would
    // find nobody. So it waits (within the timeout) until the operator is there to ask.
    let changes = querier.matching_listener().wait().map_err(zerr)?;
    let deadline = Instant::now() + timeout;
    while !querier.matching_status().wait().map_err(zerr)?.matching() {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            anyhow::bail!(
                "no operator answers at {key} within {:.0} s: is flow '{flow}' running, and '{operator}' {what} in it? (hitl-flow ps lists them)",
                timeout.as_secs_f64()
            );
        }
        changes.recv_timeout(left).map_err(zerr)?;
    }
    let mut get = querier.get();
    if let Some(bytes) = payload {
        get = get.payload(bytes);
    }
    let replies = get.wait().map_err(zerr)?;
    let reply = replies.recv().map_err(|_| {
        anyhow::anyhow!(
            "no answer from {target} within {:.0} s: is the flow running and '{operator}' {what}? (hitl-flow ps lists them)",
            timeout.as_secs_f64()
        )
    })?;
    let sample = reply
        .result()
        .map_err(|e| anyhow::anyhow!("{target} answered with an error: {e:?}"))?;
    let text = sample
        .payload()
        .try_to_string()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{target} answered something that is not JSON: {text}"))
}
