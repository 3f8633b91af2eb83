#![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

use hitl_schemas::{FlightMode, VehicleCommand, Velocity};
use mavlink::dialects::ardupilotmega::MavLandedState;

use super::*;

fn settings(autopilot: Autopilot, allow_arm: bool) -> Settings {
    Settings {
        autopilot,
        allow_arm,
        allow_terminate: false,
        takeoff_alt_m: 2.0,
        limits: Limits::default(),
        command_timeout: Duration::from_millis(500),
        land_timeout: Duration::from_secs(5),
    }
}

fn command(mode: FlightMode, vx: f64) -> VehicleCommand {
    VehicleCommand {
        mode,
        velocity: Velocity {
            vx_m_s: vx,
            ..Velocity::default()
        },
        ..VehicleCommand::default()
    }
}

fn pilot(autopilot: Autopilot, allow_arm: bool) -> Pilot {
    let mut p = Pilot::new(settings(autopilot, allow_arm));
    p.failsafe_ok = true;
    p
}

fn on_ground() -> Telemetry {
    Telemetry {
        landed_state: Some(MavLandedState::MAV_LANDED_STATE_ON_GROUND),
        ..Telemetry::default()
    }
}

fn in_air(autopilot: Autopilot) -> Telemetry {
    Telemetry {
        landed_state: Some(MavLandedState::MAV_LANDED_STATE_IN_AIR),
        armed: true,
        custom_mode: autopilot.custom_mode(Mode::Guided),
        altitude_m: 2.0,
        ..Telemetry::default()
    }
}

fn tick(p: &mut Pilot, now: Instant, t: &Telemetry) -> Vec<Action> {
    let mut out = Vec::new();
    p.tick(now, t, &mut out);
    out
}

#[test]
fn ardupilot_takes_off_guided_then_armed_then_nav_takeoff() {
    let mut p = pilot(Autopilot::Ardupilot, true);
    let now = Instant::now();
    let mut t = on_ground();
    p.command(
        &command(FlightMode::TakingOff, 0.0),
        now,
        &t,
        &mut Vec::new(),
    )
    .unwrap();
    assert_eq!(tick(&mut p, now, &t), [Action::SetMode(Mode::Guided)]);
    // Not taken up yet: sent again only after a second.
    assert_eq!(tick(&mut p, now + Duration::from_millis(50), &t), []);
    t.custom_mode = 4;
    assert_eq!(tick(&mut p, now, &t), [Action::Arm]);
    t.armed = true;
    assert_eq!(tick(&mut p, now, &t), [Action::Takeoff { altitude_m: 2.0 }]);
    assert_eq!(tick(&mut p, now, &t), []);
}

#[test]
fn it_never_arms_unless_allowed() {
    let mut p = pilot(Autopilot::Ardupilot, false);
    let now = Instant::now();
    let mut t = on_ground();
    t.custom_mode = 4;
    p.command(
        &command(FlightMode::TakingOff, 0.0),
        now,
        &t,
        &mut Vec::new(),
    )
    .unwrap();
    let mut out = Vec::new();
    assert_eq!(p.tick(now, &t, &mut out), Some(Note::ArmRefused));
    for i in 0..100 {
        let at = now + Duration::from_millis(i * 50);
        p.command(&command(FlightMode::TakingOff, 0.0), at, &t, &mut out)
            .unwrap();
        p.tick(at, &t, &mut out);
    }
    assert!(!out.contains(&Action::Arm), "{out:?}");
    assert!(!out.iter().any(|a| matches!(a, Action::Takeoff { .. })));
}

#[test]
fn px4_streams_setpoints_a_second_before_offboard() {
    let mut p = pilot(Autopilot::Px4, true);
    let now = Instant::now();
    let mut t = on_ground();
    p.command(
        &command(FlightMode::TakingOff, 0.0),
        now,
        &t,
        &mut Vec::new(),
    )
    .unwrap();
    let first = tick(&mut p, now, &t);
    assert!(matches!(first[..], [Action::Setpoint(_)]), "{first:?}");
    let later = tick(&mut p, now + Duration::from_millis(1000), &t);
    assert!(
        matches!(
            later[..],
            [Action::Setpoint(_), Action::SetMode(Mode::Guided)]
        ),
        "{later:?}"
    );
    t.custom_mode = Autopilot::Px4.custom_mode(Mode::Guided);
    let arm = tick(&mut p, now + Duration::from_millis(1050), &t);
    assert_eq!(arm.last(), Some(&Action::Arm));
    t.armed = true;
    let climb = tick(&mut p, now + Duration::from_millis(1100), &t);
    assert!(
        matches!(climb[..], [Action::Setpoint(v)] if v.vz_m_s > 0.0),
        "{climb:?}"
    );
}

#[test]
fn velocity_is_clamped_then_commands_stop_hover_then_land() {
    let ap = Autopilot::Ardupilot;
    let mut p = pilot(ap, true);
    let now = Instant::now();
    let t = in_air(ap);
    p.phase = Phase::TakingOff;
    let mut out = Vec::new();
    p.command(&command(FlightMode::Velocity, 10.0), now, &t, &mut out)
        .unwrap();
    assert!(
        matches!(out[..], [Action::Setpoint(v)] if v.vx_m_s == 2.0),
        "{out:?}"
    );
    let at = |ms| now + Duration::from_millis(ms);
    assert!(matches!(tick(&mut p, at(100), &t)[..], [Action::Setpoint(v)] if v.vx_m_s == 2.0));
    let mut out = Vec::new();
    assert_eq!(p.tick(at(500), &t, &mut out), Some(Note::Hold(Hold::Hover)));
    assert_eq!(out, [Action::Setpoint(Velocity::default())]);
    let mut out = Vec::new();
    assert_eq!(p.tick(at(5000), &t, &mut out), Some(Note::Hold(Hold::Land)));
    assert_eq!(out, [Action::Land]);
    assert_eq!(p.phase, Phase::Landing);
}

#[test]
fn velocity_on_the_ground_is_refused_and_nan_is_refused_everywhere() {
    let mut p = pilot(Autopilot::Ardupilot, true);
    let now = Instant::now();
    let mut out = Vec::new();
    assert_eq!(
        p.command(
            &command(FlightMode::Velocity, 1.0),
            now,
            &on_ground(),
            &mut out
        ),
        Err(Refusal::NotAirborne)
    );
    assert_eq!(
        p.command(
            &command(FlightMode::Landing, f64::NAN),
            now,
            &on_ground(),
            &mut out
        ),
        Err(Refusal::NonFinite("velocity.vx_m_s"))
    );
    assert!(out.is_empty());
}

#[test]
fn no_autopilot_failsafe_no_takeoff() {
    let mut p = Pilot::new(settings(Autopilot::Ardupilot, true));
    assert_eq!(
        p.command(
            &command(FlightMode::TakingOff, 0.0),
            Instant::now(),
            &on_ground(),
            &mut Vec::new()
        ),
        Err(Refusal::NoAutopilotFailsafe)
    );
    assert_eq!(p.phase, Phase::Idle);
}

#[test]
fn kill_lands_and_estop_refuses_until_reset() {
    let ap = Autopilot::Ardupilot;
    let mut p = pilot(ap, true);
    let now = Instant::now();
    let t = in_air(ap);
    p.phase = Phase::Flying;
    let mut out = Vec::new();
    p.command(&command(FlightMode::Kill, 0.0), now, &t, &mut out)
        .unwrap();
    assert_eq!(out, [Action::Land]);
    p.phase = Phase::Flying;
    let mut out = Vec::new();
    assert!(p.estop(now + Duration::from_secs(2), &t, &mut out));
    assert_eq!(out, [Action::Land]);
    assert_eq!(
        p.command(&command(FlightMode::Velocity, 1.0), now, &t, &mut out),
        Err(Refusal::EStopped)
    );
    p.reset();
    assert_eq!(p.phase, Phase::Idle);
}

#[test]
fn clamping_keeps_the_direction() {
    let v = clamp(
        Velocity {
            vx_m_s: 3.0,
            vy_m_s: 4.0,
            vz_m_s: -5.0,
            yaw_rate_rad_s: 9.0,
        },
        &Limits::default(),
    );
    assert!((v.vx_m_s - 1.2).abs() < 1e-12 && (v.vy_m_s - 1.6).abs() < 1e-12);
    assert_eq!((v.vz_m_s, v.yaw_rate_rad_s), (-1.0, 1.0));
}

#[test]
fn a_mode_change_by_someone_else_lets_go_and_is_never_fought() {
    let ap = Autopilot::Ardupilot;
    let mut p = pilot(ap, true);
    let now = Instant::now();
    let mut t = in_air(ap);
    p.phase = Phase::TakingOff;
    p.command(
        &command(FlightMode::Velocity, 1.0),
        now,
        &t,
        &mut Vec::new(),
    )
    .unwrap();
    assert!(matches!(tick(&mut p, now, &t)[..], [Action::Setpoint(_)]));
    // The RC pilot switches to LOITER (5): no setpoint, no mode change, no landing, ever.
    t.custom_mode = 5;
    let mut out = Vec::new();
    assert_eq!(p.tick(now, &t, &mut out), Some(Note::LetGo(5)));
    assert_eq!(p.phase, Phase::Idle);
    for ms in [100, 1000, 10_000] {
        assert_eq!(tick(&mut p, now + Duration::from_millis(ms), &t), []);
    }
    assert!(out.is_empty());
    assert_eq!(
        p.command(&command(FlightMode::Velocity, 1.0), now, &t, &mut out),
        Err(Refusal::NotAirborne)
    );
    // A LAND by someone else is followed: no more setpoints.
    let mut p = pilot(ap, true);
    let mut t = in_air(ap);
    p.phase = Phase::Flying;
    tick(&mut p, now, &t);
    t.custom_mode = 9;
    assert_eq!(tick(&mut p, now, &t), []);
    assert_eq!(p.phase, Phase::Landing);
}
