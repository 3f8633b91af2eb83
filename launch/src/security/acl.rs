//! Zenoh access control of a secured flow, deny by default (docs/security.md). Every session
//! of the flow — each operator on every machine, the GCS's router and `up` — carries the same
//! rules and enforces them on what it receives, so a message from a peer that may not send it
//! is dropped at the first hop, before any router could pass it on under its own name.
//!
//! Who may do what, by the common name of the certificate on the link:
//! - every lab certificate (any link, all of them QUIC with mutual TLS): see the flow — subscribe, declare
//!   queryables and liveliness interest, reply (except for another machine's operators' control
//!   verbs), query Zenoh's admin space and the operators' clocks;
//! - a machine's certificate: publish the outputs and liveliness of the operators placed on it,
//!   answer their control verbs, e-stop the flow's vehicle (and, for an agent, its own token,
//!   logs and events) — nothing else;
//! - the owning GCS's certificate: that, plus the control verbs (`@ctl`: the reset, policy load)
//!   and the agents' verbs (start, stop).
//!
//! So the vehicle's command — the arbiter's output, the arbiter on the GCS — is accepted only
//! from the GCS's certificate, whatever key expression (a wildcard included) carries it.

use serde_json::{json, Value};

use hitl_sdk::keys;

/// A secured flow's machines and what runs on each.
#[derive(Debug, Clone)]
pub struct FlowAccess {
    pub flow: String,
    /// The owning GCS's common name; its operators are `local`.
    pub owner: String,
    pub local: Vec<String>,
    /// Each agent's name (its certificate's common name) and the operators it runs.
    pub agents: Vec<(String, Vec<String>)>,
}

/// Every key a flow's sessions exchange. `**` does not reach `@` chunks, so each is named.
fn every_key() -> Vec<String> {
    [
        "**",
        "@/**",
        "hitl/*/@alive/**",
        "hitl/*/@up/**",
        "hitl/*/@ctl/**",
        "hitl/*/@clock/**",
        "hitl/*/@ports/**",
        "hitl/@agent/**",
    ]
    .map(String::from)
    .to_vec()
}

const INGRESS: &[&str] = &["ingress"];

fn rule(id: &str, messages: &[&str], flows: &[&str], keys: Vec<String>) -> Value {
    json!({ "id": id, "messages": messages, "flows": flows, "permission": "allow", "key_exprs": keys })
}

/// Every key but the control verbs', whose answers only the machine that runs the operator may
/// give (see [`flow_rules`]).
fn every_key_but_control() -> Vec<String> {
    every_key()
        .into_iter()
        .filter(|key| key != "hitl/*/@ctl/**")
        .collect()
}

/// What every lab member may do: see everything, send anything out to it, answer anything but
/// an operator's control verb.
fn lab_rules() -> Vec<Value> {
    vec![
        rule(
            "observe",
            &[
                "declare_subscriber",
                "declare_queryable",
                "declare_liveliness_subscriber",
                "liveliness_query",
            ],
            &["ingress", "egress"],
            every_key(),
        ),
        rule("answer", &["reply"], &["egress"], every_key()),
        rule("answer-in", &["reply"], INGRESS, every_key_but_control()),
        rule(
            "send",
            &["put", "delete", "query", "liveliness_token"],
            &["egress"],
            every_key(),
        ),
        rule("probe", &["query"], INGRESS, vec!["@/**".into()]),
        // Reading an operator's clock moves nothing, and the vehicle must read the arbiter's
        // to judge how old a command is (sdk/src/remote_clock.rs).
        // Nor does reading what an operator declares (`topic list`).
        rule(
            "clock",
            &["query"],
            INGRESS,
            vec![keys::ALL_CLOCKS.into(), keys::ALL_PORTS.into()],
        ),
    ]
}

/// The lab-wide rules, by id, for the policies.
const LAB_RULES: [&str; 6] = ["observe", "answer", "answer-in", "send", "probe", "clock"];

/// Only QUIC links (TLS inside): a certificate-less link never matches a subject, so it gets
/// nothing.
fn subject(id: &str, common_names: Option<&[String]>) -> Value {
    match common_names {
        Some(names) => {
            json!({ "id": id, "cert_common_names": names, "link_protocols": ["quic"] })
        }
        None => json!({ "id": id, "link_protocols": ["quic"] }),
    }
}

fn config(rules: Vec<Value>, subjects: Vec<Value>, policies: Vec<Value>) -> Value {
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// The `access_control` section of every session of `access`'s flow.
pub fn flow_rules(access: &FlowAccess) -> Value {
    let flow = &access.flow;
    let mut rules = lab_rules();
    let mut subjects = vec![subject("lab", None)];
    let mut policies = vec![json!({ "rules": LAB_RULES, "subjects": ["lab"] })];
    let machines = std::iter::once((&access.owner, &access.local, false))
        .chain(access.agents.iter().map(|(name, ops)| (name, ops, true)));
    for (index, (name, operators, is_agent)) in machines.enumerate() {
        let mut publish: Vec<String> = operators
            .iter()
            .map(|op| format!("{}/{flow}/{op}/**", keys::ROOT))
            .collect();
        let mut tokens: Vec<String> = operators.iter().map(|op| keys::alive(flow, op)).collect();
        // Only the machine an operator runs on answers for it: another certificate's "sim: ok,
        // e_stop" never reaches whoever asked the vehicle to stop.
        let answers: Vec<String> = operators
            .iter()
            .map(|op| format!("{}/{flow}/@ctl/{op}/**", keys::ROOT))
            .collect();
        if is_agent {
            publish.push(format!("{}/**", keys::agent(name)));
            tokens.push(keys::agent(name));
        }
        let subject_id = format!("machine-{index}");
        let mut granted = Vec::new();
        for (id, messages, keys) in [
            (format!("publish-{index}"), &["put", "delete"][..], publish),
            (format!("alive-{index}"), &["liveliness_token"][..], tokens),
            (format!("answer-{index}"), &["reply"][..], answers),
            // Every machine of the flow may stop its vehicle; resetting it is the owner's.
            (
                format!("stop-{index}"),
                &["query"][..],
                vec![format!("{}/{flow}/@ctl/*/{}", keys::ROOT, keys::ESTOP)],
            ),
        ] {
            // Zenoh refuses a rule without keys: a machine with nothing to publish gets none.
            if !keys.is_empty() {
                rules.push(rule(&id, messages, INGRESS, keys));
                granted.push(json!(id));
            }
        }
        if !is_agent {
            // The owner: the flow's claim, the control verbs, the agents' verbs.
            rules.push(rule(
                "claim",
                &["liveliness_token"],
                INGRESS,
                vec![keys::owners(flow)],
            ));
            rules.push(rule(
                "command",
                &["query"],
                INGRESS,
                vec![
                    format!("{}/{flow}/@ctl/**", keys::ROOT),
                    format!("{}/{}/**", keys::ROOT, keys::AGENT_CHUNK),
                ],
            ));
            granted.extend([json!("claim"), json!("command")]);
        }
        subjects.push(subject(&subject_id, Some(std::slice::from_ref(name))));
        policies.push(json!({ "rules": granted, "subjects": [subject_id] }));
    }
    config(rules, subjects, policies)
}

/// The `access_control` section of agent `name`'s own session: lab members see it; only the
/// ground stations in `grounds` may claim flows and call its verbs. Any lab member may *ask*
/// it who it is and to start a flow: a start proves its sender in the request
/// (security/proof.rs), and the agent refuses a non-ground's at once, with a line saying why,
/// instead of leaving it to wait for an answer that access control would never let through.
pub fn agent_rules(name: &str, grounds: &[String]) -> Value {
    let mut rules = lab_rules();
    rules.push(rule(
        "ask",
        &["query"],
        INGRESS,
        vec![
            keys::agent_verb(name, keys::AGENT_INFO),
            keys::agent_verb(name, keys::AGENT_START),
        ],
    ));
    rules.push(rule(
        "operators-alive",
        &["liveliness_token"],
        INGRESS,
        vec![keys::ALL_ALIVE.into()],
    ));
    rules.push(rule(
        "claim",
        &["liveliness_token"],
        INGRESS,
        vec![format!("{}/*/@up/*", keys::ROOT)],
    ));
    rules.push(rule(
        "command",
        &["query"],
        INGRESS,
        vec![format!("{}/**", keys::agent(name))],
    ));
    let lab_and_operators = [LAB_RULES.as_slice(), &["operators-alive", "ask"]].concat();
    config(
        rules,
        vec![subject("lab", None), subject("grounds", Some(grounds))],
        vec![
            json!({ "rules": lab_and_operators, "subjects": ["lab"] }),
            json!({ "rules": ["claim", "command"], "subjects": ["grounds"] }),
        ],
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    fn field() -> FlowAccess {
        FlowAccess {
            flow: "field".into(),
            owner: "gcs".into(),
            local: vec!["arbiter".into(), "expert".into()],
            agents: vec![("drone1".into(), vec!["sim".into(), "policy".into()])],
        }
    }

    /// The common names whose policies let them put on `key` (received, ingress).
    fn may_put(rules: &Value, key: &str) -> Vec<String> {
        may(rules, "put", key)
    }

    /// The common names whose policies let them send `message` on `key` (received, ingress);
    /// `*` for every lab certificate.
    fn may(rules: &Value, message: &str, key: &str) -> Vec<String> {
        let grants = |rule: &Value| {
            rule["flows"]
                .as_array()
                .unwrap()
                .contains(&json!("ingress"))
                && rule["messages"]
                    .as_array()
                    .unwrap()
                    .contains(&json!(message))
                && rule["key_exprs"].as_array().unwrap().iter().any(|k| {
                    let pattern = zenoh::key_expr::KeyExpr::new(k.as_str().unwrap()).unwrap();
                    pattern.includes(&zenoh::key_expr::KeyExpr::new(key).unwrap())
                })
        };
        let granting: Vec<&str> = rules["rules"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|r| grants(r))
            .map(|r| r["id"].as_str().unwrap())
            .collect();
        let mut names = Vec::new();
        for policy in rules["policies"].as_array().unwrap() {
            let applies = policy["rules"]
                .as_array()
                .unwrap()
                .iter()
                .any(|r| granting.contains(&r.as_str().unwrap()));
            if !applies {
                continue;
            }
            for subject in policy["subjects"].as_array().unwrap() {
                let subject = rules["subjects"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .find(|s| s["id"] == *subject)
                    .unwrap();
                match subject["cert_common_names"].as_array() {
                    Some(cns) => names.extend(cns.iter().map(|c| c.as_str().unwrap().to_owned())),
                    None => names.push("*".into()),
                }
            }
        }
        names
    }

    #[test]
    fn only_the_machine_running_an_operator_may_publish_its_outputs() {
        let rules = flow_rules(&field());
        assert_eq!(may_put(&rules, "hitl/field/arbiter/command"), ["gcs"]);
        assert_eq!(may_put(&rules, "hitl/field/sim/state"), ["drone1"]);
        assert_eq!(may_put(&rules, "hitl/@agent/drone1/log/field"), ["drone1"]);
        assert!(may_put(&rules, "hitl/field/unknown/x").is_empty());
        assert!(may_put(&rules, "hitl/other/arbiter/command").is_empty());
    }

    #[test]
    fn every_machine_of_the_flow_stops_only_the_owner_resets_only_the_operators_machine_answers() {
        let rules = flow_rules(&field());
        assert_eq!(
            may(&rules, "query", "hitl/field/@ctl/sim/estop"),
            ["gcs", "drone1"]
        );
        assert!(may(&rules, "query", "hitl/other/@ctl/sim/estop").is_empty());
        assert_eq!(
            may(&rules, "query", "hitl/field/@ctl/sim/estop/reset"),
            ["gcs"]
        );
        assert_eq!(
            may(&rules, "reply", "hitl/field/@ctl/sim/estop"),
            ["drone1"]
        );
        assert_eq!(
            may(&rules, "reply", "hitl/field/@ctl/arbiter/estop"),
            ["gcs"]
        );
        assert_eq!(may(&rules, "query", "hitl/field/@clock/arbiter"), ["*"]);
        assert_eq!(may(&rules, "reply", "hitl/field/@clock/arbiter"), ["*"]);
    }

    #[test]
    fn any_lab_member_may_ask_an_agent_to_start_only_its_grounds_may_stop_or_claim() {
        let rules = agent_rules("drone1", &["gcs".into()]);
        assert_eq!(
            may(&rules, "query", "hitl/@agent/drone1/start"),
            ["*", "gcs"]
        );
        assert_eq!(
            may(&rules, "query", "hitl/@agent/drone1/info"),
            ["*", "gcs"]
        );
        assert_eq!(may(&rules, "query", "hitl/@agent/drone1/stop"), ["gcs"]);
        assert_eq!(may(&rules, "query", "hitl/@agent/drone1/check"), ["gcs"]);
        assert_eq!(may(&rules, "liveliness_token", "hitl/f/@up/gcs-1"), ["gcs"]);
        assert!(may(&rules, "query", "hitl/@agent/drone2/start").is_empty());
    }

    #[test]
    fn rules_open_real_zenoh_sessions() {
        use zenoh::Wait;
        for rules in [flow_rules(&field()), agent_rules("drone1", &["gcs".into()])] {
            let config = json!({
                "mode": "peer",
                "listen": { "endpoints": [] },
                "scouting": { "multicast": { "enabled": false } },
                "access_control": rules,
            });
            let config = hitl_sdk::zenoh_config::to_config(&config).unwrap();
            zenoh::open(config).wait().unwrap();
        }
    }
}
