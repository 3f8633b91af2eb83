//! Examples of the safety rules: leaving the failsafe (by a stick, or by what failed being back
//! for `link_recover_ns`: both links after a link failsafe, both links and the policy after a
//! stale policy) and the e-stop, timeouts to the nanosecond, clocks that step back, garbage
//! receipt times.

mod common;

use common::*;
use hitl_op_arbiter::{
    Config, HumanSample, Input, Peer, PolicySample, State, Trigger, CLOCK_SLACK_NS,
};
use hitl_schemas::{
    ControlSource, EpisodeEventKind, EpisodeKind, FlightMode, InterventionCause, TaskOutcome,
};

const DEMO: EpisodeKind = EpisodeKind::Demonstration;
const ROLLOUT: EpisodeKind = EpisodeKind::Rollout;

type Row = (State, Trigger, State);

/// Out of the failsafe to the human, by restored links or by a stick.
const RESTORED: Row = (
    State::Failsafe,
    Trigger::LinksRestored,
    State::Repositioning,
);
const TOOK_OVER: Row = (
    State::Failsafe,
    Trigger::HumanTookOver,
    State::Repositioning,
);

/// The human (as the controller is held) and the vehicle (hovering), each received at `t`.
fn talk(world: &mut World, t: u64) -> Option<Row> {
    world.now_ns = t;
    let vehicle = Input::Vehicle {
        received_ns: t,
        mode: FlightMode::Hover,
        episode_id: 0,
    };
    let human = Input::Human(HumanSample {
        received_ns: t,
        ..world.human
    });
    let first = world.arbiter.step(t, vehicle).transition;
    first.or(world.arbiter.step(t, human).transition)
}

/// The policy, then the human and the vehicle as [`talk`], each received at `t`. (The policy
/// first: after a gap, its own sample is the first step to see it.)
fn talk_all(world: &mut World, t: u64) -> Option<Row> {
    let policy = Input::Policy(PolicySample {
        received_ns: t,
        axes: [0.1; 4],
    });
    let first = world.arbiter.step(t, policy).transition;
    first.or(talk(world, t))
}

/// `talker` talks every 50 ms after `from` and before `until`; no transition on the way.
fn keep_talking_with(
    world: &mut World,
    talker: fn(&mut World, u64) -> Option<Row>,
    from: u64,
    until: u64,
) {
    let mut t = from + 50 * MS;
    while t < until {
        assert_eq!(
            talker(world, t),
            None,
            "{} ms after {from}",
            (t - from) / MS
        );
        t += 50 * MS;
    }
}

/// Both links talk every 50 ms after `from` and before `until`; no transition on the way.
fn keep_talking(world: &mut World, from: u64, until: u64) {
    keep_talking_with(world, talk, from, until);
}

/// The human, the vehicle and the policy talk every 50 ms after `from` and before `until`.
fn keep_all_talking(world: &mut World, from: u64, until: u64) {
    keep_talking_with(world, talk_all, from, until);
}

/// A rollout whose policy fell silent (the links kept talking): in the failsafe.
fn policy_failsafe(config: Config) -> World {
    let mut world = repositioning(config);
    world.policy([0.5, 0.0, 0.0, -0.5]);
    world.deadman(true);
    world.press_start();
    world.confirm_episode();
    expect(&world, State::Autonomous);
    world.policy_alive = false;
    let step = world.until_transition();
    let row = (State::Autonomous, Trigger::PolicyStale, State::Failsafe);
    assert_eq!(step.transition, Some(row));
    world
}

/// The links are restored by a tick at `at`, not by one a nanosecond earlier.
fn restored_at(world: &mut World, at: u64) {
    let early = world.arbiter.step(at - 1, Input::Tick);
    assert_eq!(early.transition, None, "restored before {at}");
    let step = world.arbiter.step(at, Input::Tick);
    assert_eq!(step.transition, Some(RESTORED));
    assert_eq!(
        (sent(&step).mode, sent(&step).source),
        (FlightMode::Velocity, ControlSource::Human)
    );
}

/// A stale policy's failsafe does not end while the policy is silent, lost or stale, however
/// long the links have been fresh; it does once the policy too has been fresh for
/// `link_recover_ns`. The deadman alone never leaves it.
#[test]
fn a_policy_failsafe_waits_for_the_policy() {
    let recover = Config::default().link_recover_ns;
    let mut world = policy_failsafe(config(ROLLOUT));
    // Silent, the links fresh for seconds and the deadman held.
    assert!(world.run_for(3_000 * MS).is_empty());
    expect(&world, State::Failsafe);
    // Heard once, then its peer lost.
    world.policy([0.1; 4]);
    world.policy_alive = false;
    world.send(Input::PeerLost(Peer::Policy));
    assert!(world.run_for(3_000 * MS).is_empty());
    // Stale: an answer every 250 ms, each older than the timeout before the next comes.
    for _ in 0..12 {
        world.policy([0.1; 4]);
        world.policy_alive = false;
        assert!(world.run_for(240 * MS).is_empty());
    }
    expect(&world, State::Failsafe);
    // Back for good: out after `link_recover_ns`, to the human, no episode.
    world.policy([0.1; 4]);
    let back = world.policy_at_ns;
    let step = world.until_transition();
    assert_eq!(step.transition, Some(RESTORED));
    let waited = world.now_ns - back;
    assert!((recover..recover + 50 * MS).contains(&waited), "{waited}");
    assert_eq!(sent(&step).source, ControlSource::Human);
    assert_eq!(world.arbiter.episode(), None, "the episode stays ended");
}

#[test]
fn a_policy_failsafe_ends_after_exactly_link_recover_ns() {
    let recover = Config::default().link_recover_ns;
    // The links have been fresh all along: the policy's streak decides.
    let mut world = policy_failsafe(config(ROLLOUT));
    let back = world.now_ns + 10 * MS;
    assert_eq!(talk_all(&mut world, back), None);
    keep_all_talking(&mut world, back, back + recover);
    restored_at(&mut world, back + recover);

    // The policy back first, then the human: the wait counts from the human.
    let mut world = policy_failsafe(config(ROLLOUT));
    world.silence(200 * MS);
    expect(&world, State::Failsafe);
    let policy_back = world.now_ns + 10 * MS;
    world.policy([0.1; 4]);
    let back = policy_back + 100 * MS;
    assert_eq!(talk_all(&mut world, back), None);
    keep_all_talking(&mut world, back, back + recover);
    restored_at(&mut world, back + recover);

    // No wait at all: out on the step all three are fresh again.
    let config = Config {
        link_recover_ns: 0,
        ..config(ROLLOUT)
    };
    let mut world = policy_failsafe(config);
    let back = world.now_ns + 10 * MS;
    assert_eq!(talk_all(&mut world, back), Some(RESTORED));
}

#[test]
fn a_stale_policy_moment_restarts_the_wait() {
    let recover = Config::default().link_recover_ns;
    let timeout = Config::default().policy_timeout_ns;
    assert_eq!(timeout, 200 * MS);

    // A gap between two policy samples longer than the timeout; the steps inside it (the
    // links talking) still found it fresh.
    let mut world = policy_failsafe(config(ROLLOUT));
    let back = world.now_ns + 10 * MS;
    talk_all(&mut world, back);
    assert_eq!(talk(&mut world, back + 100 * MS), None);
    assert_eq!(talk(&mut world, back + timeout), None);
    let again = back + timeout + 50 * MS;
    talk_all(&mut world, again);
    keep_all_talking(&mut world, again, again + recover);
    restored_at(&mut world, again + recover);

    // The same gap with no step inside it at all (links that stay fresh across it).
    let long_links = Config {
        human_timeout_ns: 1_000 * MS,
        vehicle_timeout_ns: 1_000 * MS,
        ..config(ROLLOUT)
    };
    let mut world = policy_failsafe(long_links);
    let back = world.now_ns + 10 * MS;
    talk_all(&mut world, back);
    let again = back + timeout + 1;
    talk_all(&mut world, again);
    keep_all_talking(&mut world, again, again + recover);
    restored_at(&mut world, again + recover);

    // The policy's peer lost for a moment.
    let mut world = policy_failsafe(config(ROLLOUT));
    let back = world.now_ns + 10 * MS;
    talk_all(&mut world, back);
    keep_all_talking(&mut world, back, back + 200 * MS);
    let lost = world
        .arbiter
        .step(back + 200 * MS, Input::PeerLost(Peer::Policy));
    assert_eq!(lost.transition, None);
    let again = back + 210 * MS;
    talk_all(&mut world, again);
    keep_all_talking(&mut world, again, again + recover);
    restored_at(&mut world, again + recover);

    // A link lost for a moment restarts it as well.
    let mut world = policy_failsafe(config(ROLLOUT));
    let back = world.now_ns + 10 * MS;
    talk_all(&mut world, back);
    keep_all_talking(&mut world, back, back + 200 * MS);
    let lost = world
        .arbiter
        .step(back + 200 * MS, Input::PeerLost(Peer::Human));
    assert_eq!(lost.transition, None);
    let again = back + 210 * MS;
    talk_all(&mut world, again);
    keep_all_talking(&mut world, again, again + recover);
    restored_at(&mut world, again + recover);

    // The clock jumps back: nothing measured before counts.
    let mut world = policy_failsafe(config(ROLLOUT));
    let back = world.now_ns + 10 * MS;
    talk_all(&mut world, back);
    keep_all_talking(&mut world, back, back + 200 * MS);
    let jump = back + 150 * MS - CLOCK_SLACK_NS - MS;
    assert_eq!(world.arbiter.step(jump, Input::Tick).transition, None);
    let again = jump + MS;
    talk_all(&mut world, again);
    keep_all_talking(&mut world, again, again + recover);
    restored_at(&mut world, again + recover);
}

/// A stick leaves a stale policy's failsafe at once (with both links fresh), the policy silent.
#[test]
fn a_stick_leaves_a_policy_failsafe() {
    let mut world = policy_failsafe(config(ROLLOUT));
    world.run_for(1_000 * MS);
    world.vehicle_alive = false;
    world.run_for(600 * MS);
    world.sticks([1.0, 0.0, 0.0, 0.0]);
    expect(&world, State::Failsafe);
    // The vehicle heard again, the stick still out: that step.
    world.vehicle_alive = true;
    let step = world.vehicle(FlightMode::Hover);
    assert_eq!(step.transition, Some(TOOK_OVER));
}

/// The flow that got stuck: a rollout on a loaded machine, the policy silent for 300 ms, and a
/// scripted human who holds the deadman and never touches a stick. Once the policy answers
/// again (with the links fresh) for `link_recover_ns`, the failsafe gives the vehicle to the
/// human; the aborted episode stays aborted, and the next one starts by itself, the policy
/// flying again with the deadman held.
#[test]
fn a_policy_stall_does_not_end_the_flow() {
    let recover = Config::default().link_recover_ns;
    let config = Config {
        auto_start_after_ns: Some(100 * MS),
        ..config(ROLLOUT)
    };
    let mut world = repositioning(config);
    world.policy([0.5, 0.0, 0.0, 0.0]);
    world.deadman(true);
    let step = world.until_transition();
    let start = (State::Repositioning, Trigger::AutoStart, State::Autonomous);
    assert_eq!(step.transition, Some(start));
    world.confirm_episode();
    assert!(world.run_for(500 * MS).is_empty());

    // The policy stalls for 300 ms.
    world.policy_alive = false;
    let steps = world.run_for(300 * MS);
    let [step] = steps.as_slice() else {
        panic!("{} transitions", steps.len());
    };
    let row = (State::Autonomous, Trigger::PolicyStale, State::Failsafe);
    assert_eq!(step.transition, Some(row));
    assert_eq!(sent(step).source, ControlSource::Failsafe);
    let ended = &step.events[0];
    assert_eq!(
        (ended.episode_id, ended.kind, ended.outcome, ended.cause),
        (
            1,
            EpisodeEventKind::Ended,
            TaskOutcome::Aborted,
            InterventionCause::PolicyStale
        )
    );
    world.send(Input::Saved { episode_id: 1 });

    // It answers again: the human gets the vehicle after `link_recover_ns`.
    world.policy([0.5, 0.0, 0.0, 0.0]);
    let back = world.policy_at_ns;
    let step = world.until_transition();
    assert_eq!(step.transition, Some(RESTORED));
    let waited = world.now_ns - back;
    assert!((recover..recover + 50 * MS).contains(&waited), "{waited}");
    assert_eq!(sent(&step).source, ControlSource::Human);
    assert!(step.events.is_empty());
    assert_eq!(world.arbiter.episode(), None);

    // The next episode starts by itself, and the policy flies it.
    let step = world.until_transition();
    assert_eq!(step.transition, Some(start));
    assert_eq!(world.arbiter.episode(), Some((2, ROLLOUT)));
    assert_eq!(step.events[0].kind, EpisodeEventKind::Started);
    assert_eq!(step.events[0].episode_id, 2);
    assert_eq!(sent(&step).source, ControlSource::Policy);
    world.confirm_episode();
    assert!(world.run_for(500 * MS).is_empty());
    expect(&world, State::Autonomous);
}

/// A link failsafe: a stick leaves it at once; otherwise the links being back for
/// `link_recover_ns` do. The deadman and the policy never fly out of it.
#[test]
fn a_link_failsafe_is_left_by_a_stick_or_by_the_links_coming_back() {
    let mut world = failsafe(config(ROLLOUT));
    world.policy([0.1; 4]);
    world.deadman(true);
    let step = world.sticks([0.0, 0.0, 0.0, 0.9]);
    assert_eq!(step.transition, Some(TOOK_OVER));

    let mut world = failsafe(config(ROLLOUT));
    world.policy([0.1; 4]);
    world.deadman(true);
    let back = world.now_ns;
    let step = world.until_transition();
    assert_eq!(step.transition, Some(RESTORED));
    let waited = world.now_ns - back;
    let recover = Config::default().link_recover_ns;
    assert!((recover..recover + 50 * MS).contains(&waited), "{waited}");
    assert_eq!(sent(&step).source, ControlSource::Human);
    assert_eq!(world.arbiter.episode(), None, "the episode stays ended");

    // The policy does not matter after a lost link: lost, it does not hold the links back.
    let mut world = failsafe(config(ROLLOUT));
    world.policy([0.1; 4]);
    world.policy_alive = false;
    world.send(Input::PeerLost(Peer::Policy));
    let back = world.now_ns;
    let step = world.until_transition();
    assert_eq!(step.transition, Some(RESTORED));
    let waited = world.now_ns - back;
    assert!((recover..recover + 50 * MS).contains(&waited), "{waited}");
}

#[test]
fn links_are_restored_after_exactly_link_recover_ns() {
    let recover = Config::default().link_recover_ns;
    assert_eq!(recover, 500 * MS);
    let mut world = failsafe(config(DEMO));
    let back = world.now_ns + 10 * MS;
    assert_eq!(talk(&mut world, back), None);
    keep_talking(&mut world, back, back + recover);
    restored_at(&mut world, back + recover);

    // Another wait, to the nanosecond; none at all leaves as soon as both are fresh.
    let config = Config {
        link_recover_ns: 1_234_567,
        ..config(DEMO)
    };
    let mut world = failsafe(config);
    let back = world.now_ns + 10 * MS;
    assert_eq!(talk(&mut world, back), None);
    restored_at(&mut world, back + 1_234_567);

    let mut world = failsafe(Config {
        link_recover_ns: 0,
        ..config
    });
    let back = world.now_ns + 10 * MS;
    assert_eq!(talk(&mut world, back), Some(RESTORED));
}

#[test]
fn a_stale_moment_restarts_the_wait() {
    let recover = Config::default().link_recover_ns;
    let timeout = Config::default().human_timeout_ns;

    // A tick finds the human stale for a moment.
    let mut world = failsafe(config(DEMO));
    let back = world.now_ns + 10 * MS;
    talk(&mut world, back);
    talk(&mut world, back + 100 * MS);
    let stale = back + 100 * MS + timeout;
    assert_eq!(world.arbiter.step(stale, Input::Tick).transition, None);
    let again = stale + 10 * MS;
    talk(&mut world, again);
    keep_talking(&mut world, again, back + recover);
    assert_eq!(
        world.arbiter.step(back + recover, Input::Tick).transition,
        None
    );
    keep_talking(&mut world, back + recover - 50 * MS, again + recover);
    restored_at(&mut world, again + recover);

    // A gap between two human samples longer than the timeout, though no step saw it stale.
    let mut world = failsafe(config(DEMO));
    let back = world.now_ns + 10 * MS;
    talk(&mut world, back);
    let again = back + timeout + 50 * MS;
    talk(&mut world, again);
    keep_talking(&mut world, again, again + recover);
    restored_at(&mut world, again + recover);

    // The vehicle's link lost for a moment.
    let mut world = failsafe(config(DEMO));
    let back = world.now_ns + 10 * MS;
    talk(&mut world, back);
    keep_talking(&mut world, back, back + 200 * MS);
    let lost = world
        .arbiter
        .step(back + 200 * MS, Input::PeerLost(Peer::Vehicle));
    assert_eq!(lost.transition, None);
    let again = back + 210 * MS;
    talk(&mut world, again);
    keep_talking(&mut world, again, again + recover);
    restored_at(&mut world, again + recover);
}

#[test]
fn estop_beats_restored_links() {
    let recover = Config::default().link_recover_ns;
    let mut world = failsafe(config(DEMO));
    let back = world.now_ns + 10 * MS;
    talk(&mut world, back);
    keep_talking(&mut world, back, back + recover);
    let step = world.arbiter.step(back + recover, Input::Estop);
    assert_eq!(
        step.transition,
        Some((State::Failsafe, Trigger::Estop, State::EStop))
    );

    // After a stale policy as well.
    let mut world = policy_failsafe(config(ROLLOUT));
    let back = world.now_ns + 10 * MS;
    talk_all(&mut world, back);
    keep_all_talking(&mut world, back, back + recover);
    let step = world.arbiter.step(back + recover, Input::Estop);
    assert_eq!(
        step.transition,
        Some((State::Failsafe, Trigger::Estop, State::EStop))
    );
}

/// The flow that stalled: a scripted human never touches a stick, the machine is busy for a
/// moment at take-off, and the flow must go on by itself.
#[test]
fn a_hiccup_at_start_up_does_not_end_the_flow() {
    let config = Config {
        auto_start_after_ns: Some(100 * MS),
        ..config(DEMO)
    };
    let mut world = landed(config);
    let step = world.until_transition();
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::AutoStart));
    world.vehicle(FlightMode::TakingOff);
    let step = world.silence(200 * MS);
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::HumanStale));
    world.vehicle_mode = FlightMode::Hover;
    let step = world.until_transition();
    assert_eq!(step.transition, Some(RESTORED));
    let step = world.until_transition();
    let row = (State::Repositioning, Trigger::AutoStart, State::Manual);
    assert_eq!(step.transition, Some(row));
    assert_eq!(world.arbiter.episode(), Some((1, DEMO)));
}

/// A lost vehicle recovers as well, to the ground if it landed; the episode the failsafe ended
/// stays ended, and the next one has the next id.
#[test]
fn a_lost_vehicle_comes_back_and_the_episode_stays_ended() {
    let mut world = manual(config(DEMO));
    world.vehicle_alive = false;
    let step = world.until_transition();
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::VehicleStale));
    assert_eq!(step.events[0].kind, EpisodeEventKind::Ended);
    world.vehicle_alive = true;
    let step = world.until_transition();
    assert_eq!(step.transition, Some(RESTORED));
    assert!(step.events.is_empty());
    assert_eq!(world.arbiter.episode(), None);
    world.send(Input::Saved { episode_id: 1 });
    let step = world.press_start();
    assert_eq!(step.transition.map(|t| t.2), Some(State::Manual));
    assert_eq!(step.events[0].episode_id, 2);

    let mut world = manual(config(DEMO));
    world.vehicle_alive = false;
    world.until_transition();
    world.vehicle_alive = true;
    world.vehicle_mode = FlightMode::Landed;
    let step = world.until_transition();
    let row = (State::Failsafe, Trigger::LinksRestored, State::Landed);
    assert_eq!(step.transition, Some(row));
}

#[test]
fn estop_holds_until_a_reset_the_human_agrees_with_and_the_vehicle_has_settled() {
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
    assert!(
        world.send(Input::EstopReset).transition.is_none(),
        "the vehicle is still coming down from the e-stop"
    );
    world.vehicle(FlightMode::Hover);
    world.send_human();
    let step = world.send(Input::EstopReset);
    assert_eq!(
        step.transition,
        Some((State::EStop, Trigger::EstopReset, State::Repositioning))
    );
    let mut world = autonomous();
    world.human_estop(true);
    world.send(Input::EstopReset);
    world.human_estop(false);
    world.vehicle(FlightMode::Landed);
    world.send_human();
    let step = world.send(Input::EstopReset);
    assert_eq!(
        step.transition,
        Some((State::EStop, Trigger::EstopReset, State::Landed))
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
