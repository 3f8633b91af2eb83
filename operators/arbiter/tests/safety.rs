//! Examples of the safety rules: leaving the failsafe and the e-stop, timeouts to the
//! nanosecond, clocks that step back, garbage receipt times.

mod common;

use common::*;
use hitl_op_arbiter::{Config, HumanSample, Input, State, Trigger, CLOCK_SLACK_NS};
use hitl_schemas::{ControlSource, EpisodeKind, FlightMode};

const DEMO: EpisodeKind = EpisodeKind::Demonstration;
const ROLLOUT: EpisodeKind = EpisodeKind::Rollout;

#[test]
fn only_a_stick_leaves_failsafe() {
    let mut world = failsafe(config(ROLLOUT));
    world.policy([0.1; 4]);
    world.deadman(true);
    world.run_for(1_000 * MS);
    expect(&world, State::Failsafe);
    world.vehicle_alive = false;
    world.run_for(600 * MS);
    world.sticks([1.0, 0.0, 0.0, 0.0]);
    expect(&world, State::Failsafe);
}

#[test]
fn estop_holds_until_a_reset_the_human_agrees_with() {
    let mut world = autonomous();
    world.human_estop(true);
    let step = world.send(Input::EstopReset);
    assert!(
        step.transition.is_none(),
        "the human still holds the e-stop"
    );
    world.human_estop(false);
    world.silence(300 * MS);
    assert!(
        world.send(Input::EstopReset).transition.is_none(),
        "no human"
    );
    world.vehicle(FlightMode::Landing);
    world.send_human();
    let step = world.send(Input::EstopReset);
    assert_eq!(
        step.transition,
        Some((State::EStop, Trigger::EstopReset, State::Repositioning))
    );
}

#[test]
fn auto_start_does_not_take_off_again_after_an_estop() {
    let config = Config {
        auto_start_after_ns: Some(100 * MS),
        ..config(DEMO)
    };
    let mut world = landed(config);
    world.send(Input::Estop);
    world.send(Input::EstopReset);
    expect(&world, State::Landed);
    world.run_for(2_000 * MS);
    expect(&world, State::Landed);
}

#[test]
fn a_flying_vehicle_is_adopted_only_with_a_human() {
    let mut world = World::new(config(DEMO));
    world.vehicle(FlightMode::Hover);
    world.tick();
    expect(&world, State::Landed);
    world.send_human();
    expect(&world, State::Repositioning);
}

#[test]
fn a_clock_a_little_behind_is_the_same_time() {
    let mut world = autonomous();
    let now = world.now_ns;
    for back in [MS, 50 * MS, CLOCK_SLACK_NS] {
        let step = world.arbiter.step(now - back, Input::Tick);
        assert_eq!(step.transition, None);
        assert_eq!(sent(&step).source, ControlSource::Policy);
    }
    // Time goes on from the latest time: the policy goes stale on time.
    let policy_stale = world.policy_at_ns + Config::default().policy_timeout_ns + 1;
    let human = HumanSample {
        received_ns: policy_stale - 20 * MS,
        ..world.human
    };
    assert_eq!(
        world
            .arbiter
            .step(policy_stale - 20 * MS, Input::Human(human))
            .transition,
        None
    );
    let step = world.arbiter.step(policy_stale, Input::Tick);
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::PolicyStale));
}

#[test]
fn a_clock_that_goes_back_makes_everything_stale() {
    let mut world = autonomous();
    world.now_ns -= CLOCK_SLACK_NS + 11 * MS; // tick() adds 10 ms
    let step = world.tick();
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::HumanStale));
    assert_eq!(sent(&step).source, ControlSource::Failsafe);
    // New data is fresh again: the human can take over.
    world.vehicle(FlightMode::Hover);
    world.sticks([0.5, 0.0, 0.0, 0.0]);
    expect(&world, State::Repositioning);
}

#[test]
fn garbage_receipt_times_are_never_in_the_future() {
    let mut world = manual(config(DEMO));
    let mut sample: HumanSample = world.human;
    sample.received_ns = u64::MAX;
    world.arbiter.step(world.now_ns + MS, Input::Human(sample));
    world.wait(200 * MS);
    assert_eq!(
        world.tick().transition.map(|t| t.1),
        Some(Trigger::HumanStale)
    );

    let mut world = manual(config(DEMO));
    world.run_for(1_000 * MS);
    sample.received_ns = 0;
    let step = world.arbiter.step(world.now_ns + MS, Input::Human(sample));
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::HumanStale));
}

#[test]
fn a_stick_beats_a_stale_policy() {
    let mut world = autonomous();
    let policy_at = world.policy_at_ns;
    while world.now_ns + 10 * MS <= policy_at + Config::default().policy_timeout_ns {
        world.send_human();
    }
    expect(&world, State::Autonomous);
    // The policy is stale by this input, which also deflects a stick: the human flies.
    let step = world.sticks([0.8, 0.0, 0.0, 0.0]);
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::StickOverride));
    assert_eq!(sent(&step).source, ControlSource::Human);
}

#[test]
fn timeouts_are_measured_exactly() {
    let timeouts = Config::default();
    // The human: fresh for less than the timeout.
    let mut world = manual(config(DEMO));
    let human_limit = world.human.received_ns + timeouts.human_timeout_ns;
    assert!(world
        .arbiter
        .step(human_limit - 1, Input::Tick)
        .transition
        .is_none());
    let step = world.arbiter.step(human_limit, Input::Tick);
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::HumanStale));

    // The vehicle likewise.
    let mut world = manual(config(DEMO));
    let human = world.human;
    let limit = world.vehicle_at_ns + timeouts.vehicle_timeout_ns;
    let human_at = |t: u64| {
        Input::Human(HumanSample {
            received_ns: t,
            ..human
        })
    };
    let step = world.arbiter.step(limit - 1, human_at(limit - 1));
    assert!(step.transition.is_none());
    let step = world.arbiter.step(limit, human_at(limit));
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::VehicleStale));

    // The policy: fresh up to and including its timeout.
    let mut world = autonomous();
    let limit = world.policy_at_ns + timeouts.policy_timeout_ns;
    let human = world.human;
    let human_at = |t: u64| {
        Input::Human(HumanSample {
            received_ns: t,
            ..human
        })
    };
    world
        .arbiter
        .step(limit - 100 * MS, human_at(limit - 100 * MS));
    let step = world.arbiter.step(limit, Input::Tick);
    assert_eq!(sent(&step).source, ControlSource::Policy);
    let step = world.arbiter.step(limit + 1, Input::Tick);
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::PolicyStale));
}
