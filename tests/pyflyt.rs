//! The sim's PyFlyt engine (docs/devices/pyflyt.md) with the real PyFlyt and pybullet of
//! `.venv-pyflyt` (`scripts/setup --with pyflyt`): its processes in lockstep over their own
//! protocol (tests/python/pyflyt_check.py), the shipped flow flying to the tag with the same
//! arbiter and policy as the builtin engine, the sim's watchdog hovering then landing PyFlyt's
//! vehicle when its commands stop, and an engine that cannot start as one line and exit 1.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    path::PathBuf,
    process::Command,
    time::{Duration, Instant},
};

use hitl_flow_e2e::{
    events::{FlowEvent, UpEvents},
    process,
    watch::Watch,
    *,
};
use hitl_schemas::{ControlSource, FlightMode, VehicleState};

/// `.venv-pyflyt`'s interpreter, which the test suite's setup makes.
fn pyflyt_python() -> PathBuf {
    let python = repo().join(".venv-pyflyt/bin/python");
    assert!(
        python.is_file(),
        "{} not found: run `scripts/setup --with pyflyt`",
        python.display()
    );
    python
}

/// The sim's params for the PyFlyt engine, as the shipped flow sets them.
fn engine_params() -> String {
    format!(
        "engine: {{ pyflyt: {{ python: {} }} }}, camera: {{ width: 320, height: 240, fx: 250, \
         fy: 250 }}",
        pyflyt_python().display()
    )
}

#[test]
fn the_engine_steps_turns_and_draws_as_commanded_in_lockstep() {
    let mut check = process::Collected::spawn(
        Command::new(pyflyt_python())
            .arg(repo().join("tests/python/pyflyt_check.py"))
            .arg(repo()),
        "pyflyt_check",
    );
    // Four engine starts (each compiles PyFlyt's controllers) and about 40 s of flight.
    let status = check.wait_exit(Duration::from_secs(240));
    let text = check.output();
    eprintln!("{text}");
    assert!(status.success(), "{text}");
    assert!(text.contains("all checks hold"), "{text}");
}

#[test]
fn the_shipped_flow_flies_pyflyt_to_the_tag_with_the_same_operators() {
    const EPISODES: u64 = 3;
    let flow = repo().join("dataflows/pyflyt-goto-tag.yaml");
    let mut up = UpEvents::start(&[
        "up",
        flow.to_str().unwrap(),
        "--episodes",
        &EPISODES.to_string(),
        "--timeout",
        "240",
    ]);
    let status = up.wait_exit(Duration::from_secs(270));
    let output = up.output();
    assert!(status.success(), "{output}");
    let outcomes: Vec<String> = up
        .seen
        .iter()
        .filter_map(|e| match e {
            FlowEvent::EpisodeEnded { outcome, .. } => Some(outcome.clone()),
            _ => None,
        })
        .take(EPISODES as usize)
        .collect();
    assert_eq!(outcomes.len() as u64, EPISODES, "{output}");
    let successes = outcomes.iter().filter(|o| *o == "success").count();
    // Measured 20 of 20 (docs/benchmarks.md, "PyFlyt"); one miss is allowed for a loaded machine.
    assert!(successes as u64 >= EPISODES - 1, "{outcomes:?}\n{output}");
    assert!(
        output.contains("engine: PyFlyt 0.29.0 QuadX"),
        "the engine says what it is: {output}"
    );
    assert!(!output.contains("pybullet build time"), "{output}");
}

/// A rollout flow on PyFlyt in which the expert never takes over, flown by the policy.
fn flown_by_the_policy(name: &str) -> (UpEvents, zenoh::Session, Watch<VehicleState>) {
    let dir = temp_dir(name);
    let flow = write(
        &dir,
        "flow.yaml",
        &rollout_flight(
            name,
            &format!("spawn_set: eval, seed: 3, {}", engine_params()),
            "supervise: false",
            "",
        ),
    );
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap()]);
    up.ready("arbiter", Duration::from_secs(60));
    let session = client(up.port);
    let states = Watch::<VehicleState>::new(&session, format!("hitl/{name}/sim/state"));
    states.until("flown by the policy", Duration::from_secs(90), |s| {
        s.mode == FlightMode::Velocity && s.last_command_source == ControlSource::Policy
    });
    (up, session, states)
}

#[test]
fn estop_halts_and_lands_the_pyflyt_vehicle_and_a_stop_in_the_air_lands_it_first() {
    let name = "pyflyt-estop";
    let (mut up, _session, states) = flown_by_the_policy(name);
    // Fast enough that PyFlyt's own braking (a time constant of about 0.6 s) would still show
    // by the time `estop` has its answer; the policy flies at up to 1 m/s.
    let (flying, _) = states.until("moving at 0.4 m/s", Duration::from_secs(20), |s| {
        s.velocity_body_m_s[0].hypot(s.velocity_body_m_s[1]) > 0.4
    });
    let estop = Command::new(bin())
        .args(["estop", name, "--port", &up.port.to_string()])
        .output()
        .unwrap();
    assert!(estop.status.success(), "{}", output_text(&estop));
    // `estop` returns once the sim has answered, so it has halted: the halt is at once, the
    // first state after it has stopped moving sideways (the builtin engine's behaviour), not
    // after PyFlyt's controllers have braked.
    let answered_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let (landing, _) = states.until("landing in e-stop", Duration::from_secs(2), |s| {
        s.header.stamp_ns > answered_ns && s.last_command_source == ControlSource::Estop
    });
    let sideways = landing.velocity_body_m_s[0].hypot(landing.velocity_body_m_s[1]);
    eprintln!(
        "e-stop at {:.2} m/s: {sideways:.3} m/s in its first state ({:?}, {:.2} m)",
        flying.velocity_body_m_s[0].hypot(flying.velocity_body_m_s[1]),
        landing.mode,
        landing.altitude_m
    );
    assert!(sideways < 0.1, "{landing:?}");
    assert!(landing.altitude_m > 0.3, "{landing:?}");
    // Stopped while still in the air: the sim lands it on PyFlyt's physics before it exits.
    up.signal(libc::SIGINT);
    let status = up.wait_exit(Duration::from_secs(30));
    let output = up.output();
    assert!(status.success(), "{output}");
    assert!(
        output.contains("landing first") && output.contains("landed after"),
        "{output}"
    );
    assert!(!output.contains("PyFlyt physics process ended"), "{output}");
}

#[test]
fn killing_the_arbiter_the_sim_hovers_then_lands_the_pyflyt_vehicle() {
    let (mut up, _session, states) = flown_by_the_policy("pyflyt-kill-arbiter");
    send_signal(up.started("arbiter", Duration::from_secs(5)), libc::SIGKILL);
    let killed = Instant::now();
    // The sim's watchdog (command_timeout_s 0.1, land_timeout_s 1.5), on PyFlyt's physics.
    let (hover, _) = states.until("hovering", Duration::from_secs(2), |s| {
        s.mode == FlightMode::Hover
    });
    assert!(hover.watchdog_active, "{hover:?}");
    let (landing, _) = states.until("landing", Duration::from_secs(3), |s| {
        s.mode == FlightMode::Landing
    });
    let (landed, _) = states.until("landed", Duration::from_secs(15), |s| {
        s.mode == FlightMode::Landed
    });
    eprintln!(
        "kill -9 arbiter: hover, landing from {:.2} m, landed at {:.3} m after {:.1} s",
        landing.altitude_m,
        landed.altitude_m,
        killed.elapsed().as_secs_f64()
    );
    // Landed means touching something and no longer descending: here the floor (the body
    // rests a centimetre or two above it).
    assert!(landed.altitude_m < 0.05, "{landed:?}");
    up.signal(libc::SIGINT);
    let status = up.wait_exit(Duration::from_secs(30));
    assert!(status.success(), "{}", up.output());
}

#[test]
fn an_engine_that_cannot_start_is_one_line_and_exit_1() {
    let dir = temp_dir("pyflyt-missing");
    // An interpreter without PyFlyt: the flow's own .venv.
    let flow = write(
        &dir,
        "flow.yaml",
        &format!(
            "name: pyflyt-missing\noperators:\n  sim:\n    op: sim\n    params: {{ world: {}, \
             engine: {{ pyflyt: {{ python: {} }} }} }}\n",
            world().display(),
            python().display()
        ),
    );
    let (status, output) = run_until(&flow, "sim");
    assert!(!status.success(), "{output}");
    let errors: Vec<&str> = output
        .lines()
        .filter(|l| l.contains("sim |") && l.contains("ERROR"))
        .collect();
    assert_eq!(errors.len(), 1, "{output}");
    assert!(
        errors[0].contains("cannot import PyFlyt")
            && errors[0].contains("scripts/setup --with pyflyt"),
        "{}",
        errors[0]
    );
    assert!(output.contains("'sim' exited with code 1"), "{output}");

    // No interpreter at all, and a param the engine cannot honour: `check` says which.
    for (params, field, says) in [
        (
            "engine: { pyflyt: { python: /nonexistent/python } }".to_owned(),
            "engine.pyflyt.python",
            "scripts/setup --with pyflyt",
        ),
        (
            format!("{}, process_noise_m_s: 0.1", engine_params()),
            "process_noise_m_s",
            "builtin engine only",
        ),
        (
            format!("{}, image: {{ blur_px: 1.0 }}", engine_params()),
            "image",
            "builtin engine only",
        ),
    ] {
        let flow = write(
            &dir,
            "check.yaml",
            &format!(
                "name: pyflyt-check\noperators:\n  sim:\n    op: sim\n    params: {{ world: {}, \
                 {params} }}\n",
                world().display()
            ),
        );
        let output = Command::new(bin())
            .arg("check")
            .arg(&flow)
            .output()
            .unwrap();
        let text = output_text(&output);
        assert!(!output.status.success(), "{params}: {text}");
        assert!(
            text.contains(field) && text.contains(says) && text.contains("check.yaml"),
            "{params}: {text}"
        );
    }
}
