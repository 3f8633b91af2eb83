//! A vehicle whose commands stop fails safe: kill the policy that flies the simulated vehicle and
//! its watchdog hovers it at once, then lands it.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::time::{Duration, Instant};

use hitl_flow_e2e::*;
use hitl_schemas::{FlightMode, VehicleState};
use zenoh::Wait;

#[test]
fn killing_the_policy_hovers_then_lands_the_vehicle() {
    let dir = temp_dir("failsafe");
    // The policy comes back only after the vehicle has landed.
    let policy_lines = format!(
        "    params: {{ model: {} }}\n    restart: {{ policy: on-failure, max_restarts: 1, backoff_ms: 5000 }}",
        repo().join("policies/goto-tag.onnx").display()
    );
    let flow = write(
        &dir,
        "failsafe.yaml",
        &policy_flight(
            "failsafe",
            "{ command: policy/command }",
            "command_timeout_s: 0.3, land_timeout_s: 1.5",
            &policy_lines,
        ),
    );
    let mut up = Running::start(&["up", flow.to_str().unwrap()]);
    let policy = up.pid_of("policy", Duration::from_secs(30));
    let session = client(up.port);
    let states = session
        .declare_subscriber("hitl/failsafe/sim/state")
        .wait()
        .unwrap();
    let next_state = |deadline: Instant| -> VehicleState {
        let left = deadline.saturating_duration_since(Instant::now());
        let sample = states
            .recv_timeout(left)
            .unwrap()
            .expect("no vehicle state in time");
        hitl_schemas::decode(&sample.payload().to_bytes()).unwrap()
    };
    let wait_for = |what: &str, timeout: Duration, want: &dyn Fn(&VehicleState) -> bool| {
        let deadline = Instant::now() + timeout;
        loop {
            let state = next_state(deadline);
            if want(&state) {
                return state;
            }
            assert!(
                Instant::now() < deadline,
                "never {what}; last state {state:?}"
            );
        }
    };
    wait_for("flown by the policy", Duration::from_secs(30), &|s| {
        s.mode == FlightMode::Velocity && !s.watchdog_active
    });

    send_signal(policy, libc::SIGKILL);
    let killed = Instant::now();
    wait_for("hovering on the watchdog", Duration::from_secs(2), &|s| {
        s.mode == FlightMode::Hover && s.watchdog_active
    });
    let hovered = killed.elapsed();
    wait_for("landing", Duration::from_secs(4), &|s| {
        matches!(s.mode, FlightMode::Landing | FlightMode::Landed)
    });
    let landed = wait_for("landed", Duration::from_secs(6), &|s| {
        s.mode == FlightMode::Landed
    });
    assert!(landed.altitude_m.abs() < 1e-9, "{landed:?}");
    eprintln!(
        "hover {:.0} ms after the kill, landed after {:.1} s",
        hovered.as_secs_f64() * 1e3,
        killed.elapsed().as_secs_f64()
    );
    assert!(
        hovered < Duration::from_millis(800),
        "hover took {hovered:?}"
    );
    up.signal(libc::SIGINT);
    up.wait_exit(Duration::from_secs(30));
}
