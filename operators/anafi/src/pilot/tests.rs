//! The pilot's rules, on a drone that does what it is asked one tick later.

use hitl_schemas::ControlSource;
use proptest::prelude::*;

use super::*;
use crate::{DroneSettings, Gains};

const COMMAND_TIMEOUT: Duration = Duration::from_millis(500);
const LAND_TIMEOUT: Duration = Duration::from_secs(5);

fn pilot(allow_takeoff: bool) -> Pilot {
    Pilot::new(Settings {
        allow_takeoff,
        limits: Limits::default(),
        command_timeout: COMMAND_TIMEOUT,
        land_timeout: LAND_TIMEOUT,
        velocity: VelocityLoop {
            gains: Gains::default(),
            drone: DroneSettings::default(),
        },
    })
}

fn command(mode: FlightMode, vx: f64) -> VehicleCommand {
    VehicleCommand {
        mode,
        velocity: Velocity {
            vx_m_s: vx,
            ..Velocity::default()
        },
        source: ControlSource::Policy,
        ..VehicleCommand::default()
    }
}

fn hovering() -> Seen {
    Seen {
        flying: FlyingState::Hovering,
        velocity_body_m_s: Some([0.0; 3]),
    }
}

/// The drone: takes off or lands when asked.
fn obey(seen: &mut Seen, action: Option<Action>) {
    match action {
        Some(Action::TakeOff) => seen.flying = FlyingState::Hovering,
        Some(Action::Land) => seen.flying = FlyingState::Landed,
        None => {}
    }
}

#[test]
fn a_velocity_command_in_the_air_tilts_towards_it() {
    let mut p = pilot(false);
    let t0 = Instant::now();
    let seen = hovering();
    assert_eq!(
        p.command(&command(FlightMode::Velocity, 1.0), t0, &seen),
        Ok(None)
    );
    let tick = p.tick(t0 + Duration::from_millis(50), &seen);
    assert!(tick.percent.pitch > 0, "{tick:?}");
    assert_eq!(tick.action, None);
}

#[test]
fn on_the_ground_velocity_is_refused_and_takeoff_needs_allow_takeoff() {
    let t0 = Instant::now();
    let ground = Seen::default();
    let mut p = pilot(false);
    assert_eq!(
        p.command(&command(FlightMode::Velocity, 1.0), t0, &ground),
        Err(Refusal::NotAirborne)
    );
    assert_eq!(
        p.command(&command(FlightMode::TakingOff, 0.0), t0, &ground),
        Err(Refusal::TakeoffNotAllowed)
    );
    let mut p = pilot(true);
    assert_eq!(
        p.command(&command(FlightMode::TakingOff, 0.0), t0, &ground),
        Ok(Some(Action::TakeOff))
    );
    assert_eq!(p.phase, Phase::TakingOff);
    // Not taken up within a second: asked again, not every tick.
    assert_eq!(
        p.tick(t0 + Duration::from_millis(100), &ground).action,
        None
    );
    assert_eq!(
        p.tick(t0 + Duration::from_millis(1100), &ground).action,
        Some(Action::TakeOff)
    );
    let tick = p.tick(t0 + Duration::from_millis(1200), &hovering());
    assert_eq!((p.phase, tick.action), (Phase::Flying, None));
}

#[test]
fn when_commands_stop_it_hovers_then_lands() {
    let mut p = pilot(false);
    let t0 = Instant::now();
    let mut seen = hovering();
    p.command(&command(FlightMode::Velocity, 1.0), t0, &seen)
        .unwrap_or_default();
    let tick = p.tick(t0 + COMMAND_TIMEOUT, &seen);
    assert_eq!(tick.hold_changed, Some(Hold::Hover));
    assert_eq!(tick.percent, Percent::default());
    assert_eq!(tick.action, None);
    let tick = p.tick(t0 + LAND_TIMEOUT, &seen);
    assert_eq!(tick.hold_changed, Some(Hold::Land));
    assert_eq!(tick.action, Some(Action::Land));
    obey(&mut seen, tick.action);
    let tick = p.tick(t0 + LAND_TIMEOUT + Duration::from_millis(50), &seen);
    assert!(tick.landed);
    assert_eq!(p.phase, Phase::Idle);
}

#[test]
fn kill_lands_and_so_does_landing() {
    for mode in [FlightMode::Kill, FlightMode::Landing] {
        let mut p = pilot(false);
        let t0 = Instant::now();
        assert_eq!(
            p.command(&command(mode, 0.0), t0, &hovering()),
            Ok(Some(Action::Land))
        );
    }
}

#[test]
fn a_reset_waits_for_the_ground() {
    let mut p = pilot(false);
    let t0 = Instant::now();
    let mut seen = hovering();
    let (entered, action) = p.estop(t0, &seen);
    assert!(entered);
    assert_eq!(action, Some(Action::Land));
    assert!(!p.reset(&seen), "refused in the air");
    assert_eq!(
        p.command(&command(FlightMode::Velocity, 1.0), t0, &seen),
        Err(Refusal::EStopped)
    );
    obey(&mut seen, action);
    assert!(p.reset(&seen));
    assert!(!p.estopped);
}

#[derive(Debug, Clone)]
enum Step {
    Command(FlightMode, f64),
    Estop,
    Reset,
    Wait(u64),
}

fn step() -> impl Strategy<Value = Step> {
    let mode = prop_oneof![
        Just(FlightMode::Velocity),
        Just(FlightMode::Hover),
        Just(FlightMode::TakingOff),
        Just(FlightMode::Landing),
        Just(FlightMode::Landed),
        Just(FlightMode::Kill),
    ];
    prop_oneof![
        8 => (mode, prop_oneof![-3.0..3.0f64, hitl_testkit::hostile_f64()])
            .prop_map(|(m, v)| Step::Command(m, v)),
        1 => Just(Step::Estop),
        1 => Just(Step::Reset),
        3 => (1u64..8000).prop_map(Step::Wait),
    ]
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config())]

    /// Whatever the flow sends: no takeoff unless allowed; after an e-stop nothing but a landing
    /// until a reset on the ground; no tilt once commands have been quiet for the timeout; every
    /// percentage in range.
    #[test]
    fn safety_holds_for_any_sequence(
        allow_takeoff in any::<bool>(),
        airborne_at_start in any::<bool>(),
        steps in proptest::collection::vec(step(), 1..60),
    ) {
        let mut p = pilot(allow_takeoff);
        let mut now = Instant::now();
        let mut seen = if airborne_at_start { hovering() } else { Seen::default() };
        let mut last_accepted: Option<Instant> = None;
        for step in steps {
            let mut actions = Vec::new();
            match step {
                Step::Command(mode, vx) => {
                    if let Ok(action) = p.command(&command(mode, vx), now, &seen) {
                        prop_assert!(!p.estopped);
                        prop_assert!(vx.is_finite(), "a non-finite command acted on");
                        last_accepted = Some(now);
                        actions.push(action);
                    }
                }
                Step::Estop => {
                    let (_, action) = p.estop(now, &seen);
                    prop_assert!(action != Some(Action::TakeOff));
                    actions.push(action);
                }
                Step::Reset => {
                    let was_airborne = seen.flying.airborne();
                    let done = p.reset(&seen);
                    prop_assert!(!(done && was_airborne), "a reset in the air");
                }
                Step::Wait(ms) => now += Duration::from_millis(ms),
            }
            let tick = p.tick(now, &seen);
            actions.push(tick.action);
            for action in actions.into_iter().flatten() {
                prop_assert!(
                    !(action == Action::TakeOff && (!allow_takeoff || p.estopped)),
                    "took off: allowed {allow_takeoff}, e-stop {}", p.estopped
                );
                obey(&mut seen, Some(action));
            }
            let tilt = tick.percent != Percent::default();
            if p.estopped {
                prop_assert!(!tilt, "moved in e-stop: {:?}", tick.percent);
            }
            if last_accepted.is_none_or(|at| now.saturating_duration_since(at) >= COMMAND_TIMEOUT) {
                prop_assert!(!tilt, "moved without a fresh command: {:?}", tick.percent);
            }
            for x in [tick.percent.roll, tick.percent.pitch, tick.percent.yaw, tick.percent.gaz] {
                prop_assert!((-100..=100).contains(&x));
            }
        }
    }
}
