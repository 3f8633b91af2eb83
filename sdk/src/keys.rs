//! Key expressions (DESIGN §3). Every key a flow uses is built here and nowhere else.
//!
//! Chunks that start with `@` are verbatim in Zenoh 1.x — `**` does not match them — so
//! liveliness and control keys never reach a recorder subscribed to `hitl/<flow>/**`.

/// Prefix of everything hitl-flow publishes.
pub const ROOT: &str = "hitl";

/// `hitl/<flow>/<operator>/<output>`: where an output's data is published.
pub fn data(flow: &str, operator: &str, output: &str) -> String {
    format!("{ROOT}/{flow}/{operator}/{output}")
}

/// Whether what is put on key `a` reaches a subscriber on `b` (or the other way round): Zenoh's
/// own rule — `**` matches every data key, never a verbatim `@` chunk. Two strings that are not
/// key expressions match only when equal.
pub fn intersects(a: &str, b: &str) -> bool {
    use zenoh::key_expr::KeyExpr;
    match (KeyExpr::try_from(a), KeyExpr::try_from(b)) {
        (Ok(a), Ok(b)) => a.intersects(&b),
        _ => a == b,
    }
}

/// `hitl/<flow>/@alive/<operator>`: the operator's liveliness token.
pub fn alive(flow: &str, operator: &str) -> String {
    format!("{ROOT}/{flow}/@alive/{operator}")
}

/// Liveliness of every operator of every flow.
pub const ALL_ALIVE: &str = "hitl/*/@alive/*";

/// `hitl/<flow>/@up/<owner>`: the liveliness token of the `hitl-flow up` that owns the flow;
/// `owner` is `<host>-<pid>`. One flow has one owner at a time.
pub fn owner(flow: &str, owner: &str) -> String {
    format!("{ROOT}/{flow}/@up/{owner}")
}

/// Every owner token of `flow`.
pub fn owners(flow: &str) -> String {
    format!("{ROOT}/{flow}/@up/*")
}

/// Every operator's liveliness token of `flow`.
pub fn all_alive(flow: &str) -> String {
    format!("{ROOT}/{flow}/@alive/*")
}

/// `hitl/<flow>/@ctl/<operator>/<verb>`: an operator's control queryable.
pub fn control(flow: &str, operator: &str, verb: &str) -> String {
    format!("{ROOT}/{flow}/@ctl/{operator}/{verb}")
}

/// `hitl/<flow>/@clock/<operator>`: every operator's clock, answered by the SDK with its
/// `now_ns` (8 bytes, little-endian), so that a receiver can estimate the offset between its
/// clock and the sender's (see [`crate::RemoteClock`]).
pub fn clock(flow: &str, operator: &str) -> String {
    format!("{ROOT}/{flow}/@clock/{operator}")
}

/// `hitl/<flow>/@time`: the flow's time in a `clock: sim` flow, put by the simulator at each
/// step (8 bytes, little-endian ns since the Unix epoch; see `flow_time`).
pub fn flow_time(flow: &str) -> String {
    format!("{ROOT}/{flow}/@time")
}

/// `hitl/<flow>/@step/<operator>`: answered by the SDK of every operator of a `clock: sim` flow
/// with a JSON [`crate::flow_time::StepReport`], for the lock-step barrier.
pub fn step(flow: &str, operator: &str) -> String {
    format!("{ROOT}/{flow}/@step/{operator}")
}

/// Every operator's clock of every flow (for access rules).
pub const ALL_CLOCKS: &str = "hitl/*/@clock/*";

/// `hitl/<flow>/@ports/<operator>`: what the operator declares, answered by the SDK as JSON
/// ([`crate::ports::Ports`]): its inputs and outputs with their keys and types.
pub fn ports(flow: &str, operator: &str) -> String {
    format!("{ROOT}/{flow}/@ports/{operator}")
}

/// Every operator's ports of every flow (for access rules).
pub const ALL_PORTS: &str = "hitl/*/@ports/*";

/// Control verbs of a `policy` operator: send it a model, ask what it runs.
pub const POLICY_LOAD: &str = "policy/load";
/// Every operator's params as they are now and which may change (answered by the SDK for every
/// node; `hitl-flow param get|list|dump`).
pub const PARAM_GET: &str = "param/get";
/// Change one live param (`{"param": NAME, "value": VALUE}`), checked as the flow file's params
/// are; answered by operators that make a [`crate::LiveParams`] (`hitl-flow param set`).
pub const PARAM_SET: &str = "param/set";
pub const POLICY_INFO: &str = "policy/info";

/// Control verb of every operator that can stop the vehicle — the arbiter and the vehicle
/// operator answer it directly, so an e-stop works with the arbiter dead. Every request stops,
/// whatever it carries: the vehicle lands in place and holds in EStop until [`ESTOP_RESET`].
/// Reply JSON [`crate::control::EstopReply`]. `hitl-flow estop FLOW` asks
/// `control(flow, "*", ESTOP)`: `*` matches any operator chunk. A verb of its own, so a flood of
/// resets never crowds out a stop (each verb has its own queue), and access rules can let every
/// station of a flow stop its vehicle but only the owner reset it.
pub const ESTOP: &str = "estop";

/// Control verb that leaves the e-stop: the explicit reset every e-stop waits for. Each
/// operator decides whether it is safe (the vehicle: only once landed; the arbiter: not while
/// the controller still holds its e-stop) and answers `ok: false` with why when it is not.
pub const ESTOP_RESET: &str = "estop/reset";

/// The chunk under which agents (`hitl-flow agent`) live: `hitl/@agent/<name>/...`. Verbatim
/// like every `@` chunk, so no flow's `**` ever reaches an agent's keys.
pub const AGENT_CHUNK: &str = "@agent";

/// `hitl/@agent/<name>`: the liveliness token of the agent called `name`.
pub fn agent(name: &str) -> String {
    format!("{ROOT}/{AGENT_CHUNK}/{name}")
}

/// Liveliness of every agent on the network.
pub const ALL_AGENTS: &str = "hitl/@agent/*";

/// `hitl/@agent/<name>/<verb>`: a queryable of the agent (`info`, `start`, `stop`).
pub fn agent_verb(name: &str, verb: &str) -> String {
    format!("{ROOT}/{AGENT_CHUNK}/{name}/{verb}")
}

/// The info queryable of every agent.
pub const ALL_AGENTS_INFO: &str = "hitl/@agent/*/info";

/// Agent verbs: what it is and runs; start a flow's operators; stop one or all of them.
pub const AGENT_INFO: &str = "info";
pub const AGENT_START: &str = "start";
pub const AGENT_STOP: &str = "stop";
/// Agent verb: could these operators run here (`hitl-flow check`)? Nothing starts.
pub const AGENT_CHECK: &str = "check";

/// `hitl/@agent/<name>/log/<flow>`: the log lines of the flow's operators on that agent.
pub fn agent_log(name: &str, flow: &str) -> String {
    format!("{ROOT}/{AGENT_CHUNK}/{name}/log/{flow}")
}

/// `hitl/@agent/<name>/event/<flow>`: how each of the flow's operators on that agent ended.
pub fn agent_event(name: &str, flow: &str) -> String {
    format!("{ROOT}/{AGENT_CHUNK}/{name}/event/{flow}")
}

/// Splits a liveliness key back into `(flow, operator)`.
pub fn parse_alive(key: &str) -> Option<(&str, &str)> {
    let mut parts = key.split('/');
    match (
        parts.next(),
        parts.next(),
        parts.next(),
        parts.next(),
        parts.next(),
    ) {
        (Some(ROOT), Some(flow), Some("@alive"), Some(operator), None) => Some((flow, operator)),
        _ => None,
    }
}

/// Splits a data key back into `(flow, operator, output)`.
pub fn parse_data(key: &str) -> Option<(&str, &str, &str)> {
    let mut parts = key.split('/');
    match (
        parts.next(),
        parts.next(),
        parts.next(),
        parts.next(),
        parts.next(),
    ) {
        (Some(ROOT), Some(flow), Some(operator), Some(output), None)
            if !operator.starts_with('@') =>
        {
            Some((flow, operator, output))
        }
        _ => None,
    }
}

/// Splits a control key back into `(flow, operator, verb)`; the verb may have several chunks.
pub fn parse_control(key: &str) -> Option<(&str, &str, &str)> {
    let mut parts = key.splitn(5, '/');
    match (
        parts.next(),
        parts.next(),
        parts.next(),
        parts.next(),
        parts.next(),
    ) {
        (Some(ROOT), Some(flow), Some("@ctl"), Some(operator), Some(verb)) if !verb.is_empty() => {
            Some((flow, operator, verb))
        }
        _ => None,
    }
}

/// True if `name` can be a flow, operator or output name: it becomes one key chunk, so no
/// `/`, no wildcard characters, no leading `@`.
pub fn is_valid_name(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('@')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_parse_back() {
        assert_eq!(parse_alive(&alive("f", "op")), Some(("f", "op")));
        assert_eq!(
            parse_data(&data("f", "op", "out")),
            Some(("f", "op", "out"))
        );
        assert_eq!(parse_data(&alive("f", "op")), None);
        assert_eq!(
            parse_control(&control("f", "arbiter", ESTOP)),
            Some(("f", "arbiter", "estop"))
        );
        assert_eq!(
            parse_control(&control("f", "policy", POLICY_LOAD)),
            Some(("f", "policy", "policy/load"))
        );
        assert_eq!(parse_control(&alive("f", "op")), None);
        assert!(is_valid_name("camera_1"));
        assert!(!is_valid_name("a/b"));
        assert!(!is_valid_name("@ctl"));
        assert!(!is_valid_name("*"));
        assert_eq!(agent("drone1"), "hitl/@agent/drone1");
        assert_eq!(
            agent_verb("drone1", AGENT_START),
            "hitl/@agent/drone1/start"
        );
        assert_eq!(parse_alive(&agent("drone1")), None);
    }
}
