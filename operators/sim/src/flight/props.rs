//! Whatever the peers send, in any order and at any time — NaN, ±inf, 1e300 and subnormal
//! commands, every flight mode, stamps and sequence numbers at 0 and `u64::MAX`, e-stops and
//! resets, episode events, the clock jumping back or days ahead — the vehicle side never
//! panics, everything it would publish is finite, the vehicle stays within its limits, and an
//! e-stopped vehicle only lands.

use std::{
    sync::LazyLock,
    time::{Duration, Instant},
};

use hitl_schemas::{
    first_non_finite, ControlSource, EpisodeEventKind, EpisodeKind, Header, Velocity,
};
use hitl_testkit::{edge_u64, hostile_f64};
use proptest::prelude::*;

use super::*;

static WORLD: LazyLock<World> = LazyLock::new(crate::world::shipped_world);
/// With a pillar, turned starts and gusts.
static HARD: LazyLock<World> = LazyLock::new(crate::world::hard_world);

#[derive(Debug, Clone)]
enum Input {
    Command(VehicleCommand),
    Estop,
    Reset,
    Episode(EpisodeEvent),
    Step,
    /// The operator is stopping: a landing step.
    LandStep,
    Imu,
}

/// One of a command's velocities (m/s or rad/s): sane 6 times in 16.
fn speed() -> impl Strategy<Value = f64> {
    prop_oneof![6 => -3.0..3.0f64, 10 => hostile_f64()]
}

fn header() -> impl Strategy<Value = Header> {
    (edge_u64(), edge_u64()).prop_map(|(seq, stamp_ns)| Header {
        seq,
        stamp_ns,
        ..Default::default()
    })
}

fn mode() -> impl Strategy<Value = FlightMode> {
    prop_oneof![
        1 => Just(FlightMode::Landed),
        1 => Just(FlightMode::TakingOff),
        1 => Just(FlightMode::Hover),
        3 => Just(FlightMode::Velocity),
        1 => Just(FlightMode::Landing),
        // Rare: a kill ends the episode's flight.
        1 => Just(FlightMode::Kill),
    ]
}

fn source() -> impl Strategy<Value = ControlSource> {
    prop_oneof![
        Just(ControlSource::None),
        Just(ControlSource::Human),
        Just(ControlSource::Policy),
        Just(ControlSource::Failsafe),
        Just(ControlSource::Estop),
        Just(ControlSource::Script),
    ]
}

fn command() -> impl Strategy<Value = VehicleCommand> {
    (
        header(),
        mode(),
        [speed(), speed(), speed(), speed()],
        source(),
    )
        .prop_map(|(header, mode, [vx, vy, vz, yaw], source)| VehicleCommand {
            header,
            mode,
            velocity: Velocity {
                vx_m_s: vx,
                vy_m_s: vy,
                vz_m_s: vz,
                yaw_rate_rad_s: yaw,
            },
            source,
            chain: Default::default(),
        })
}

fn episode_event() -> impl Strategy<Value = EpisodeEvent> {
    let kind = prop_oneof![
        3 => Just(EpisodeEventKind::Started),
        1 => Just(EpisodeEventKind::Ended),
        1 => Just(EpisodeEventKind::Discarded),
        1 => Just(EpisodeEventKind::InterventionStarted),
        1 => Just(EpisodeEventKind::InterventionEnded),
        1 => Just(EpisodeEventKind::Saved),
    ];
    let episode_kind = prop_oneof![Just(EpisodeKind::Demonstration), Just(EpisodeKind::Rollout)];
    (
        header(),
        prop_oneof![0u64..4, edge_u64()],
        kind,
        episode_kind,
    )
        .prop_map(|(header, episode_id, kind, episode_kind)| EpisodeEvent {
            header,
            episode_id,
            kind,
            episode_kind,
            ..EpisodeEvent::default()
        })
}

fn input() -> impl Strategy<Value = Input> {
    prop_oneof![
        6 => command().prop_map(Input::Command),
        1 => Just(Input::Estop),
        1 => Just(Input::Reset),
        1 => episode_event().prop_map(Input::Episode),
        8 => Just(Input::Step),
        1 => Just(Input::LandStep),
        1 => Just(Input::Imu),
    ]
}

/// How far the clock moves before an input (ms): mostly ahead a little, sometimes back, and
/// sometimes by days either way.
fn clock_step() -> impl Strategy<Value = i64> {
    prop_oneof![
        8 => 0i64..60,
        2 => -5_000i64..5_000,
        1 => Just(1_000_000_000),
        1 => Just(-1_000_000_000),
    ]
}

/// `base` moved by `ms`, or `base` where the platform's clock cannot go that far.
fn at(base: Instant, ms: i64) -> Instant {
    let d = Duration::from_millis(ms.unsigned_abs());
    if ms >= 0 {
        base.checked_add(d)
    } else {
        base.checked_sub(d)
    }
    .unwrap_or(base)
}

fn settings(process_noise_m_s: f64) -> Settings {
    Settings {
        watchdog: Watchdog {
            command_timeout: Duration::from_millis(300),
            land_timeout: Duration::from_secs(5),
        },
        spawn_set: SpawnSet::Eval,
        seed: 7,
        light_variation: 0.25,
        process_noise_m_s,
        camera: hitl_pinhole::CameraParams::default(),
    }
}

/// What must hold after every input; `Err` says what broke.
fn invariants(flight: &Flight, stamp_ns: u64, now: Instant) -> Result<(), TestCaseError> {
    let broken = |why: String| Err(TestCaseError::fail(why));
    let limits = &flight.world.vehicle;
    let v = &flight.episode.vehicle;
    let state = flight.state(stamp_ns, now);
    let pose = flight.pose(stamp_ns);
    let published = [
        first_non_finite(&state),
        first_non_finite(&pose),
        first_non_finite(&flight.target(stamp_ns)),
        flight.obstacle(stamp_ns).and_then(|o| first_non_finite(&o)),
    ];
    if let Some(field) = published.into_iter().flatten().next() {
        return broken(format!("{field} is not finite: {state:?} {pose:?}"));
    }
    if state.header.stamp_ns != stamp_ns {
        return broken("the stamp is not the step's".into());
    }
    for k in 0..3 {
        if state.velocity_body_m_s[k].abs() > limits.max_velocity_m_s[k] + 1e-9 {
            return broken(format!(
                "velocity {:?} over the limits",
                state.velocity_body_m_s
            ));
        }
    }
    if v.yaw_rate.abs() > limits.max_yaw_rate_deg_s.to_radians() + 1e-9 || !v.yaw.is_finite() {
        return broken(format!("yaw rate {} or yaw {}", v.yaw_rate, v.yaw));
    }
    if state.altitude_m < 0.0 {
        return broken(format!("below the floor: {}", state.altitude_m));
    }
    let norm = pose.orientation.iter().map(|c| c * c).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > 1e-9 {
        return broken(format!("orientation norm {norm}"));
    }
    let view = flight.view(stamp_ns);
    if !(view.position.iter().all(|c| c.is_finite()) && view.yaw.is_finite()) {
        return broken(format!("the camera's view {view:?}"));
    }
    Ok(())
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config())]

    #[test]
    fn whatever_arrives_the_vehicle_stays_finite_and_within_its_limits(
        inputs in prop::collection::vec((input(), clock_step(), edge_u64()), 0..60),
        noise in prop_oneof![Just(0.0), Just(0.05), Just(10.0)],
        hard in any::<bool>(),
    ) {
        let base = Instant::now();
        let mut now = base;
        let world = if hard { HARD.clone() } else { WORLD.clone() };
        let mut flight = Flight::new(world, settings(noise), now, Dynamics::Kinematic).unwrap();
        for (input, ms, stamp_ns) in inputs {
            now = at(now, ms);
            match &input {
                Input::Command(c) => {
                    let accepted = flight.command(c, now);
                    let v = &c.velocity;
                    let finite = [v.vx_m_s, v.vy_m_s, v.vz_m_s, v.yaw_rate_rad_s]
                        .iter()
                        .all(|c| c.is_finite());
                    prop_assert_eq!(finite, !matches!(accepted, Accepted::NonFinite { .. }));
                }
                Input::Estop => {
                    flight.estop().unwrap();
                    let v = &flight.episode.vehicle.velocity_body;
                    prop_assert!(v.x == 0.0 && v.y == 0.0, "still moving: {v:?}");
                }
                Input::Reset => { flight.reset(); }
                Input::Episode(e) => { flight.episode(e, now).unwrap(); }
                Input::Step => flight.step(now).unwrap(),
                Input::LandStep => flight.land_step(now).unwrap(),
                Input::Imu => {
                    let imu = flight.imu(stamp_ns);
                    prop_assert_eq!(first_non_finite(&imu), None, "{:?}", imu);
                }
            }
            if let Err(broken) = invariants(&flight, stamp_ns, now) {
                return Err(TestCaseError::fail(format!("after {input:?}: {broken}")));
            }
            if flight.is_estopped() {
                prop_assert_eq!(flight.setpoint(now).mode, FlightMode::Landing);
                if matches!(input, Input::Step) {
                    let mode = flight.episode.vehicle.mode;
                    prop_assert!(
                        matches!(mode, FlightMode::Landing | FlightMode::Landed | FlightMode::Kill),
                        "e-stopped but {:?}", mode
                    );
                }
            }
        }
    }
}

/// The vehicle side's answer to a flood: a million NaN commands leave it hovering where it was.
#[test]
fn a_million_non_finite_commands_are_no_command() {
    let t0 = Instant::now();
    let mut flight = Flight::new(WORLD.clone(), settings(0.0), t0, Dynamics::Kinematic).unwrap();
    let start = flight.pose(1).position_m;
    let nan = VehicleCommand {
        mode: FlightMode::Velocity,
        velocity: Velocity {
            vx_m_s: f64::NAN,
            ..Velocity::default()
        },
        ..VehicleCommand::default()
    };
    for i in 0..1_000_000u64 {
        let now = t0 + Duration::from_micros(i);
        assert!(matches!(
            flight.command(&nan, now),
            Accepted::NonFinite { .. }
        ));
        if i % 5_000 == 0 {
            flight.step(now).unwrap();
        }
    }
    assert_eq!(flight.state(1, t0).velocity_body_m_s, [0.0; 3]);
    assert_eq!(flight.pose(1).position_m, start);
}

/// Gusts push a hovering vehicle over the ground, and the same way for the same seed and
/// episode; in the easy world (no gusts, no process noise) it stays exactly where it was.
#[test]
fn gusts_push_a_hovering_vehicle_the_same_way_every_run() {
    let drift = |world: &World| {
        let t0 = Instant::now();
        let mut flight =
            Flight::new(world.clone(), settings(0.0), t0, Dynamics::Kinematic).unwrap();
        let hover = VehicleCommand {
            mode: FlightMode::Hover,
            ..VehicleCommand::default()
        };
        let start = Vector3::from(flight.pose(1).position_m);
        let mut furthest = 0.0f64;
        // 30 s at 200 Hz.
        for i in 1..=6_000u64 {
            let now = t0 + Duration::from_millis(5 * i);
            flight.command(&hover, now);
            flight.step(now).unwrap();
            furthest = furthest.max((Vector3::from(flight.pose(1).position_m) - start).norm());
        }
        (flight.pose(1).position_m, furthest)
    };
    let (end, furthest) = drift(&HARD);
    assert!(furthest > 0.1, "gusts moved the vehicle only {furthest} m");
    assert_eq!(end, drift(&HARD).0);
    assert_eq!(drift(&WORLD).1, 0.0);
}

/// An episode ends only by its own id: an end of another one (the episode before, or a peer
/// sending any id) leaves the running episode flying; its own end stops it.
#[test]
fn only_the_running_episodes_end_ends_it() {
    let t0 = Instant::now();
    let mut flight = Flight::new(WORLD.clone(), settings(0.0), t0, Dynamics::Kinematic).unwrap();
    let event = |episode_id, kind| EpisodeEvent {
        episode_id,
        kind,
        ..EpisodeEvent::default()
    };
    assert!(flight
        .episode(&event(4, EpisodeEventKind::Started), t0)
        .unwrap());
    for other in [0, 3, 5, u64::MAX] {
        flight
            .episode(&event(other, EpisodeEventKind::Ended), t0)
            .unwrap();
        flight
            .episode(&event(other, EpisodeEventKind::Discarded), t0)
            .unwrap();
        assert!(
            !flight.episode_over(),
            "an end of episode {other} ended episode 4"
        );
    }
    flight
        .episode(&event(4, EpisodeEventKind::Ended), t0)
        .unwrap();
    assert!(flight.episode_over());
}
