//! The anafi operator (docs/devices/anafi.md) with the real Olympe of `.venv-olympe`
//! (`scripts/setup --with anafi`) and no drone: its Olympe process imports all it uses and
//! replays an H.264 MP4 through Pdraw, Olympe's video pipeline (tests/python/anafi_check.py);
//! against an address where no drone answers the operator says so in one line and exits 1 after
//! `connect_timeout_s`, not Olympe's 45 s; an interpreter without Olympe is one line too; the
//! shipped flow checks, and its params fail `check` at their field. What a drone would answer
//! (its state, takeoff, piloting) is not tested here: the pilot's rules and the velocity loop are
//! the crate's property tests, on a first-order model.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{path::PathBuf, process::Command, time::Duration};

use hitl_flow_e2e::{process, *};

/// `.venv-olympe`'s interpreter, which the test suite's setup makes.
fn olympe_python() -> PathBuf {
    let python = repo().join(".venv-olympe/bin/python");
    assert!(
        python.is_file(),
        "{} not found: run `scripts/setup --with anafi`",
        python.display()
    );
    python
}

fn anafi_flow(name: &str, params: &str) -> PathBuf {
    let dir = temp_dir(name);
    write(
        &dir,
        "flow.yaml",
        &format!(
            "name: {name}\noperators:\n  anafi:\n    op: anafi\n    restart: {{ policy: never \
             }}\n    params: {{ {params} }}\n"
        ),
    )
}

fn errors_of(output: &str) -> Vec<&str> {
    output
        .lines()
        .filter(|l| l.contains("anafi |") && l.contains("ERROR"))
        .collect()
}

#[test]
fn the_olympe_process_imports_all_it_uses_and_replays_an_mp4_through_pdraw() {
    let mut check = process::Collected::spawn(
        Command::new(olympe_python())
            .arg(repo().join("tests/python/anafi_check.py"))
            .arg(repo()),
        "anafi_check",
    );
    let status = check.wait_exit(Duration::from_secs(180));
    let text = check.output();
    eprintln!("{text}");
    assert!(status.success(), "{text}");
    assert!(text.contains("all checks hold"), "{text}");
}

#[test]
fn no_drone_at_the_address_is_one_line_and_exit_1_after_connect_timeout() {
    // Nothing answers ARSDK discovery on loopback: Olympe would try for about 45 s.
    let flow = anafi_flow(
        "anafi-nodrone",
        &format!(
            "python: {}, ip: 127.0.0.1, connect_timeout_s: 3",
            olympe_python().display()
        ),
    );
    let (status, output) = run_until(&flow, "anafi");
    assert!(!status.success(), "{output}");
    let errors = errors_of(&output);
    assert_eq!(errors.len(), 1, "{output}");
    assert!(
        errors[0].contains("no Anafi connected at 127.0.0.1 within 3s")
            && errors[0].contains("Wi-Fi"),
        "names the address, the wait and what to check: {}",
        errors[0]
    );
    assert!(output.contains("'anafi' exited with code 1"), "{output}");
}

#[test]
fn an_interpreter_without_olympe_is_one_line_and_exit_1() {
    // The flow's own .venv has no Olympe.
    let flow = anafi_flow(
        "anafi-noolympe",
        &format!("python: {}, ip: 127.0.0.1", python().display()),
    );
    let (status, output) = run_until(&flow, "anafi");
    assert!(!status.success(), "{output}");
    let errors = errors_of(&output);
    assert_eq!(errors.len(), 1, "{output}");
    assert!(
        errors[0].contains("cannot import olympe")
            && errors[0].contains("scripts/setup --with anafi"),
        "{}",
        errors[0]
    );
}

#[test]
fn the_shipped_flow_checks_and_bad_params_fail_check_at_their_field() {
    let shipped = repo().join("dataflows/devices/anafi-goto-tag.yaml");
    let out = Command::new(bin())
        .arg("check")
        .arg(&shipped)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", output_text(&out));

    let python = olympe_python();
    for (params, field, says) in [
        (
            "python: /nonexistent/python".to_owned(),
            "python",
            "scripts/setup --with anafi",
        ),
        (
            format!("python: {}, ip: anafi.local", python.display()),
            "ip",
            "no IP address",
        ),
        (
            format!(
                "python: {}, limits: {{ vertical_m_s: 3.0 }}",
                python.display()
            ),
            "limits.vertical_m_s",
            "must be in",
        ),
        (
            format!("python: {}, allow_takof: true", python.display()),
            "allow_takof",
            "allow_takeoff",
        ),
    ] {
        let flow = anafi_flow("anafi-check", &params);
        let out = Command::new(bin())
            .arg("check")
            .arg(&flow)
            .output()
            .unwrap();
        let text = output_text(&out);
        assert!(!out.status.success(), "{params}: {text}");
        assert!(
            text.contains(field) && text.contains(says) && text.contains("flow.yaml"),
            "{params}: {text}"
        );
    }
}
