//! `hitl-flow estop FLOW [--reset]`: one query to every operator of the flow that answers the
//! `estop` control verb, or the `estop/reset` verb (the arbiter and the vehicle operator, each
//! directly, so it works with the arbiter dead); prints each answer as it arrives, named by the
//! key it came on (the operator asked), not by what the answer says of itself.

use std::{process::ExitCode, time::Duration};

use anyhow::Context;
use hitl_sdk::keys;
use zenoh::{
    query::{ConsolidationMode, QueryTarget},
    Wait,
};

/// Emergency stop: the vehicle lands where it is and stays in EStop until `--reset`.
///
/// Sends one e-stop request to every operator of FLOW that answers it — the arbiter and the
/// vehicle operator each answer directly, so the stop reaches the vehicle even when the arbiter
/// is dead — and prints one line per operator that answered. From any state the vehicle stops
/// on its next command and lands in place; nothing (not the policy, not the sticks) moves it
/// again until an explicit `hitl-flow estop FLOW --reset`.
///
/// The reset is a verb of its own, which each operator judges: the vehicle leaves its e-stop
/// only once it has landed, the arbiter only while the human is heard, not holding the
/// controller's e-stop, and the vehicle is down or hovering. In a secured flow every station
/// may stop the vehicle; only the owning ground station may reset it.
///
/// Exit code of a stop: 0 when at least one operator obeyed. Of a reset: 0 when every operator
/// that answered reset. 1 when none answered within --timeout.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow estop sim-goto-tag            # stop now: land in place, stay in EStop\n  \
    hitl-flow estop sim-goto-tag --reset    # leave EStop once it is safe to fly again\n  \
    hitl-flow ps                            # which flows run, and their operators")]
pub struct Args {
    /// The flow's name, as `hitl-flow ps` lists it (the `name:` of its dataflow file).
    flow: String,
    /// Leave EStop instead of entering it: the explicit reset every e-stop waits for.
    #[arg(long)]
    reset: bool,
    /// Seconds to collect answers for.
    #[arg(long, default_value_t = 2.0)]
    timeout: f64,
    #[command(flatten)]
    port: super::RemoteArg,
}

/// One operator's answer, as far as it could be read.
#[derive(Debug, PartialEq)]
struct Answer {
    ok: bool,
    line: String,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let flow = args.flow.as_str();
    if !keys::is_valid_name(flow) {
        anyhow::bail!("'{flow}' is not a flow name (letters, digits, `_-.`; `hitl-flow ps` lists the running flows)");
    }
    let timeout = Duration::try_from_secs_f64(args.timeout)
        .ok()
        .filter(|t| !t.is_zero())
        .context("--timeout must be a positive number of seconds")?;
    let what = if args.reset { "reset" } else { "e-stop" };
    let session = super::remote_session(&args.port)?;
    let verb = if args.reset {
        keys::ESTOP_RESET
    } else {
        keys::ESTOP
    };
    let key = keys::control(flow, "*", verb);
    let replies = session
        .get(&key)
        .target(QueryTarget::All)
        .consolidation(ConsolidationMode::None)
        .timeout(timeout)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))
        .with_context(|| format!("cannot send the {what} to flow '{flow}'"))?;
    let (mut answered, mut obeyed) = (0usize, 0usize);
    // Ends when every queryable has answered, or at the timeout.
    while let Ok(reply) = replies.recv() {
        let answer = match reply.result() {
            Ok(sample) => read_answer(
                flow,
                sample.key_expr().as_str(),
                &sample.payload().to_bytes(),
            ),
            Err(error) => Answer {
                ok: false,
                line: format!(
                    "{flow}/?: {what} failed: {}",
                    String::from_utf8_lossy(&error.payload().to_bytes())
                ),
            },
        };
        answered += 1;
        if answer.ok {
            obeyed += 1;
            println!("{}", answer.line);
        } else {
            eprintln!("{}", answer.line);
        }
    }
    if answered == 0 {
        anyhow::bail!(
            "no operator of flow '{flow}' answered the {what} within {} s: is the flow running, and \
             does it have an arbiter or a vehicle operator? (`hitl-flow ps` lists running flows; \
             another router: --port, or --connect ENDPOINT)",
            timeout.as_secs_f64()
        );
    }
    if obeyed == 0 {
        anyhow::bail!("no operator of flow '{flow}' obeyed the {what} ({answered} answered, every one refused)");
    }
    if args.reset && obeyed < answered {
        anyhow::bail!(
            "the reset of flow '{flow}' was refused by {} of {answered} operator(s) (see above); \
             the vehicle stays in EStop until every one resets — run it again once it has landed",
            answered - obeyed
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Reads one reply, tolerating anything: JSON `{ok, operator, state, message}` with any field
/// missing, or not JSON at all (then it counts as a refusal and is printed as it came).
fn read_answer(flow: &str, key: &str, payload: &[u8]) -> Answer {
    let from_key = keys::parse_control(key).map_or("?", |(_, operator, _)| operator);
    let text = String::from_utf8_lossy(payload);
    let Ok(serde_json::Value::Object(reply)) = serde_json::from_str::<serde_json::Value>(&text)
    else {
        return Answer {
            ok: false,
            line: format!(
                "{flow}/{from_key}: answered something that is not a JSON object: {text}"
            ),
        };
    };
    let field = |name: &str| reply.get(name).and_then(serde_json::Value::as_str);
    // The operator is the one whose key answered — whom we asked; an answer that names another
    // does not count (access rules decide who may answer on a key, not the answer's text).
    let claimed = field("operator").filter(|claimed| *claimed != from_key);
    let ok = claimed.is_none()
        && reply
            .get("ok")
            .and_then(serde_json::Value::as_bool)
            .unwrap_or(false);
    let mut line = format!("{flow}/{from_key}: {}", if ok { "ok" } else { "REFUSED" });
    if let Some(claimed) = claimed {
        line.push_str(&format!(" (answered as '{claimed}': not counted)"));
    }
    if let Some(state) = field("state") {
        line.push_str(&format!(", state {state}"));
    }
    if let Some(message) = field("message").filter(|m| !m.is_empty()) {
        line.push_str(&format!(": {message}"));
    }
    if !reply.contains_key("ok") {
        line.push_str(&format!(" (no \"ok\" in the answer: {text})"));
    }
    Answer { ok, line }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_are_read_tolerantly() {
        let key = keys::control("f", "sim", keys::ESTOP);
        let full = read_answer(
            "f",
            &key,
            br#"{"ok": true, "operator": "sim", "state": "EStop", "message": "landing in place"}"#,
        );
        assert_eq!(full.line, "f/sim: ok, state EStop: landing in place");
        assert!(full.ok);
        let bare = read_answer("f", &key, br#"{"ok": true}"#);
        assert_eq!(
            bare,
            Answer {
                ok: true,
                line: "f/sim: ok".into()
            }
        );
        let refused = read_answer("f", &key, br#"{"ok": false, "message": "no"}"#);
        assert_eq!(refused.line, "f/sim: REFUSED: no");
        let no_ok = read_answer("f", &key, br#"{"state": "EStop"}"#);
        assert!(!no_ok.ok);
        assert!(no_ok.line.contains("no \"ok\""), "{}", no_ok.line);
        let garbage = read_answer("f", &key, b"stopped");
        assert!(!garbage.ok);
        assert!(garbage.line.ends_with(": stopped"), "{}", garbage.line);
        let impostor = read_answer("f", &key, br#"{"ok": true, "operator": "arbiter"}"#);
        assert!(!impostor.ok);
        assert_eq!(
            impostor.line,
            "f/sim: REFUSED (answered as 'arbiter': not counted)"
        );
    }
}
