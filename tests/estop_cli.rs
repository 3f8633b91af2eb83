//! `hitl-flow estop FLOW [--reset]` against fake operators over real Zenoh: a router and two
//! operator sessions in this process answer `hitl/<flow>/@ctl/<operator>/estop` (and
//! `.../estop/reset`), as the arbiter
//! and the vehicle operator do; the real binary must ask both with one query and report each.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    process::{Command, Output},
    sync::mpsc::{self, Receiver},
    time::Duration,
};

use hitl_flow_e2e::*;
use zenoh::Wait;

/// A Zenoh router on a free loopback port, and the liveliness tokens it has seen.
struct Router {
    port: u16,
    _session: zenoh::Session,
    _tokens: zenoh::pubsub::Subscriber<()>,
    alive: Receiver<String>,
}

fn router() -> Router {
    let port = free_port();
    let config = zenoh::Config::from_json5(&format!(
        r#"{{ mode: "router", listen: {{ endpoints: ["tcp/127.0.0.1:{port}"] }}, scouting: {{ multicast: {{ enabled: false }} }} }}"#
    ))
    .unwrap();
    let session = zenoh::open(config).wait().unwrap();
    let (tx, alive) = mpsc::sync_channel(1024);
    let tokens = session
        .liveliness()
        .declare_subscriber("hitl/*/@alive/*")
        .callback(move |sample| {
            let _ = tx.try_send(sample.key_expr().to_string());
        })
        .wait()
        .unwrap();
    Router {
        port,
        _session: session,
        _tokens: tokens,
        alive,
    }
}

/// An operator that answers `estop` and `estop/reset` with `reply`, and hands over the verb of
/// every request it is sent.
struct FakeOperator {
    asked: Receiver<String>,
    _session: zenoh::Session,
    _queryable: zenoh::query::Queryable<()>,
    _token: zenoh::liveliness::LivelinessToken,
}

fn fake_operator(router: &Router, flow: &str, name: &str, reply: &'static str) -> FakeOperator {
    let session = client(router.port);
    let prefix = format!("hitl/{flow}/@ctl/{name}/");
    // `estop/**` is the stop verb and the reset verb under it.
    let key = format!("{prefix}estop/**");
    let (tx, asked) = mpsc::sync_channel(1024);
    let queryable = session
        .declare_queryable(&key)
        .callback(move |query| {
            // The verb asked for, and the operator's own key to answer on (the query's key
            // holds the `*` the CLI asks every operator with).
            let asked = query.key_expr().as_str();
            let verb = asked
                .split_once("/@ctl/")
                .and_then(|(_, rest)| rest.split_once('/'))
                .map_or("?", |(_, verb)| verb);
            let _ = tx.try_send(verb.to_owned());
            query
                .reply(format!("{prefix}{verb}"), reply)
                .wait()
                .unwrap();
        })
        .wait()
        .unwrap();
    // Declared after the queryable on the same session: once the router has the token, it has
    // the queryable too.
    let alive = format!("hitl/{flow}/@alive/{name}");
    let token = session.liveliness().declare_token(&alive).wait().unwrap();
    loop {
        let seen = router
            .alive
            .recv_timeout(Duration::from_secs(10))
            .expect("the router never saw the fake operator's token");
        if seen == alive {
            break;
        }
    }
    FakeOperator {
        asked,
        _session: session,
        _queryable: queryable,
        _token: token,
    }
}

fn estop(port: u16, args: &[&str]) -> Output {
    Command::new(bin())
        .arg("estop")
        .args(args)
        .args(["--port", &port.to_string()])
        .output()
        .unwrap()
}

/// The verb the operator was asked next.
fn asked(operator: &FakeOperator) -> String {
    operator
        .asked
        .recv_timeout(Duration::from_secs(5))
        .expect("the operator was never asked")
}

#[test]
fn estop_asks_every_operator_of_the_flow_at_once_and_reports_each() {
    let router = router();
    let arbiter = fake_operator(
        &router,
        "drone",
        "arbiter",
        r#"{"ok": true, "operator": "arbiter", "state": "EStop", "message": "landing in place"}"#,
    );
    let sim = fake_operator(
        &router,
        "drone",
        "sim",
        r#"{"ok": true, "operator": "sim", "state": "EStop"}"#,
    );
    let other_flow = fake_operator(
        &router,
        "other",
        "arbiter",
        r#"{"ok": true, "operator": "arbiter"}"#,
    );

    let output = estop(router.port, &["drone"]);
    let text = output_text(&output);
    assert!(output.status.success(), "{text}");
    assert_eq!(asked(&arbiter), "estop");
    assert_eq!(asked(&sim), "estop");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let mut lines: Vec<&str> = stdout.lines().collect();
    lines.sort_unstable();
    assert_eq!(
        lines,
        [
            "drone/arbiter: ok, state EStop: landing in place",
            "drone/sim: ok, state EStop"
        ],
        "{text}"
    );

    let output = estop(router.port, &["drone", "--reset"]);
    assert!(output.status.success(), "{}", output_text(&output));
    assert_eq!(asked(&arbiter), "estop/reset");
    assert_eq!(asked(&sim), "estop/reset");

    assert!(
        other_flow.asked.try_recv().is_err(),
        "an e-stop of one flow reached another flow's operator"
    );
}

#[test]
fn estop_fails_loudly_when_nobody_answers_or_everyone_refuses() {
    let router = router();
    let output = estop(router.port, &["ghost", "--timeout", "0.3"]);
    let text = output_text(&output);
    assert_eq!(output.status.code(), Some(1), "{text}");
    assert!(
        text.contains("no operator of flow 'ghost' answered the e-stop"),
        "{text}"
    );
    assert!(text.contains("hitl-flow ps"), "{text}");

    let refusing = fake_operator(
        &router,
        "refusing",
        "arbiter",
        r#"{"ok": false, "operator": "arbiter", "state": "Manual", "message": "no vehicle"}"#,
    );
    let output = estop(router.port, &["refusing"]);
    let text = output_text(&output);
    assert_eq!(output.status.code(), Some(1), "{text}");
    assert_eq!(asked(&refusing), "estop");
    assert!(
        text.contains("refusing/arbiter: REFUSED, state Manual: no vehicle"),
        "{text}"
    );
    assert!(text.contains("every one refused"), "{text}");
}

#[test]
fn estop_help_teaches_what_it_does() {
    let output = Command::new(bin())
        .args(["estop", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{help}");
    for needle in ["lands", "EStop", "--reset", "hitl-flow estop sim-goto-tag"] {
        assert!(help.contains(needle), "no {needle:?} in:\n{help}");
    }
}
