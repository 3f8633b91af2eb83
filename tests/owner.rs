//! One flow, one owner: a second `hitl-flow up` of a flow that is already running refuses to
//! start and says where the first runs, instead of joining it and mixing the two flows'
//! messages; a flow of another name runs beside it, and once the owner stops the name is free.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{process::Command, time::Duration};

use hitl_flow_e2e::{events::UpEvents, *};

const WAIT: Duration = Duration::from_secs(30);

fn flow(dir: &std::path::Path, name: &str) -> std::path::PathBuf {
    write(
        dir,
        &format!("{name}.yaml"),
        &format!(
            "\
name: {name}
operators:
  ticker: {{ op: ticker, params: {{ rate_hz: 20 }} }}
  sink: {{ op: sink, inputs: {{ tick: ticker/tick }} }}
"
        ),
    )
}

#[test]
fn a_second_up_of_a_running_flow_is_refused_naming_the_first() {
    let dir = temp_dir("owner");
    let port = free_port();
    let owned = flow(&dir, "owned");
    let mut first = UpEvents::start_on(port, &["up", owned.to_str().unwrap()]);
    first.started("sink", WAIT);

    let second = Command::new(bin())
        .args(["up", owned.to_str().unwrap()])
        .env("HITL_ROUTER_PORT", port.to_string())
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    let text = output_text(&second);
    assert!(!second.status.success(), "the second up ran:\n{text}");
    assert!(
        text.contains("flow 'owned' is already running: `hitl-flow up` on host")
            && text.contains(&format!("pid {}", first.child.id())),
        "{text}"
    );
    assert!(!text.contains("started '"), "it started something:\n{text}");

    // Another name on the same network is another flow: it runs.
    let other = flow(&dir, "other");
    let mut beside = UpEvents::start_on(port, &["up", other.to_str().unwrap()]);
    beside.started("sink", WAIT);
    beside.signal(libc::SIGINT);
    assert!(beside.wait_exit(WAIT).success(), "{}", beside.output());

    // Once the owner has stopped, the name is free again.
    first.signal(libc::SIGINT);
    assert!(first.wait_exit(WAIT).success(), "{}", first.output());
    let mut again = UpEvents::start_on(port, &["up", owned.to_str().unwrap()]);
    again.started("sink", WAIT);
    again.signal(libc::SIGINT);
    assert!(again.wait_exit(WAIT).success(), "{}", again.output());
}
