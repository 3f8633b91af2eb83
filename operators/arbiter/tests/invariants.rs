//! DESIGN §6's invariants as properties: random sequences of up to 200 inputs, with a clock
//! that stalls, jumps and runs backwards, garbage axes and receipt times. `random::model`
//! checks every step (no policy command without a fresh human holding the deadman and a fresh
//! policy; takeovers answered at once; e-stop absorbing; stale links → failsafe; the failsafe
//! left only by a stick, or by both links fresh ≥ `link_recover_ns` after a link failsafe, or
//! by both links and the policy fresh ≥ `link_recover_ns` after a stale policy; commands within
//! limits and signed; every transition in the table; no panics).

mod random;

use std::collections::HashSet;

use hitl_op_arbiter::{
    Config, HumanSample, Input, Peer, PolicySample, State, Trigger, TRANSITIONS,
};
use hitl_schemas::{ControlSource, EpisodeEventKind, EpisodeKind, FlightMode, InterventionCause};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{RngAlgorithm, TestRng, TestRunner};
use random::model::Model;
use random::{Clock, Event, Received, MS, S};

fn start_ns() -> impl Strategy<Value = u64> {
    prop_oneof![
        3 => Just(1_700_000_000_000_000_000u64),
        1 => Just(0u64),
        1 => any::<u64>(),
        1 => Just(u64::MAX),
    ]
}

fn run(model: &mut Model, events: Vec<(Clock, Event)>) -> Result<(), TestCaseError> {
    for (clock, event) in events {
        model.step(clock, event)?;
    }
    Ok(())
}

fn human(axes: [f32; 4], deadman: bool, start: bool) -> Event {
    let sample = HumanSample {
        received_ns: 0,
        stamp_ns: 0,
        axes,
        deadman,
        estop: false,
        start,
        end: false,
    };
    Event::Human(sample, Received::Now)
}

fn policy_sample(axes: [f32; 4]) -> PolicySample {
    PolicySample {
        received_ns: 0,
        axes,
    }
}

fn policy(axes: [f32; 4]) -> Event {
    Event::Policy(policy_sample(axes), Received::Now)
}

fn vehicle(mode: FlightMode) -> Event {
    Event::Vehicle(mode, 0, Received::Now)
}

/// A rollout the policy flies, whatever the (random) config.
fn flying_rollout(config: Config) -> Result<Model, TestCaseError> {
    let config = Config {
        episode_kind: EpisodeKind::Rollout,
        ..config
    };
    let mut model = Model::new(config, 1_000_000 * MS);
    let step = Clock::Forward(10 * MS);
    for event in [
        human([0.0; 4], false, false),
        vehicle(FlightMode::Hover),
        policy([0.3, -0.2, 0.0, 0.1]),
        human([0.0; 4], true, true),
    ] {
        model.step(step, event)?;
    }
    prop_assert_eq!(model.arbiter.state(), State::Autonomous);
    Ok(model)
}

/// While the policy flies: ticks, fresh policy outputs and vehicle states, and a human holding
/// the deadman with centred sticks.
fn calm() -> impl Strategy<Value = (Clock, Event)> {
    let event = prop_oneof![
        Just(Event::Other(Input::Tick)),
        random::axes().prop_map(policy),
        Just(vehicle(FlightMode::Velocity)),
        Just(human([0.0; 4], true, false)),
    ];
    ((0..10 * MS).prop_map(Clock::Forward), event)
}

/// A human sample that releases the deadman or pushes a stick past any threshold (≤ 0.99).
fn takeover() -> impl Strategy<Value = HumanSample> {
    let stick = (
        0usize..4,
        prop_oneof![Just(1.0f32), Just(-1.0f32), 0.995f32..=1.0],
    );
    (any::<bool>(), prop::option::of(stick)).prop_filter_map("a takeover", |(deadman, stick)| {
        let mut axes = [0.0f32; 4];
        if let Some((i, value)) = stick {
            axes[i] = value;
        }
        (!deadman || stick.is_some()).then_some(HumanSample {
            received_ns: 0,
            stamp_ns: 0,
            axes,
            deadman,
            estop: false,
            start: false,
            end: false,
        })
    })
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config())]

    /// The main property: every invariant after every step of any sequence.
    #[test]
    fn invariants_hold_for_any_inputs(
        config in random::config(),
        start in start_ns(),
        events in random::events(200),
    ) {
        run(&mut Model::new(config, start), events)?;
    }

    /// Thresholds and limits changed while it flies (`hitl-flow param set`), to anything: every
    /// invariant still holds after every step, every command within the limits of its time.
    #[test]
    fn invariants_hold_when_retuned_in_flight(
        config in random::config(),
        events in random::events(200),
        retunes in prop::collection::vec((0usize..200, random::retune()), 0..6),
    ) {
        let mut model = flying_rollout(config)?;
        for (i, (clock, event)) in events.into_iter().enumerate() {
            for (_, (threshold, limits)) in retunes.iter().filter(|(at, _)| *at == i) {
                model.retune(*threshold, *limits);
            }
            model.step(clock, event)?;
        }
    }
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config_with_cases(2_000))]

    /// From a flying rollout, anything may happen; the invariants hold.
    #[test]
    fn invariants_hold_from_a_flying_rollout(
        config in random::config(),
        events in random::events(200),
    ) {
        let mut model = flying_rollout(config)?;
        run(&mut model, events)?;
    }

    /// However long the policy has flown, a takeover gives the human the command of that very
    /// input, and starts an intervention with its cause.
    #[test]
    fn a_takeover_is_answered_by_the_same_step(
        config in random::config(),
        calm in prop::collection::vec(calm(), 0..100),
        sample in takeover(),
    ) {
        let mut model = flying_rollout(config)?;
        run(&mut model, calm)?;
        prop_assume!(model.arbiter.state() == State::Autonomous);
        // A vehicle link that runs out at the takeover's moment is a failsafe first (the model
        // checks that row); the calm stream may leave it quiet that long.
        prop_assume!(model.vehicle_fresh_after(MS), "the vehicle heard at the takeover");
        let step = model.step(Clock::Forward(MS), Event::Human(sample, Received::Now))?;
        let command = step.command.clone().ok_or_else(|| TestCaseError::fail("no command"))?;
        prop_assert_eq!(command.source, ControlSource::Human);
        let (trigger, cause) = if sample.deadman {
            (Trigger::StickOverride, InterventionCause::StickOverride)
        } else {
            (Trigger::DeadmanReleased, InterventionCause::DeadmanRelease)
        };
        prop_assert_eq!(step.transition, Some((State::Autonomous, trigger, State::Manual)));
        // (A `Started` sent again may come with it.)
        let events: Vec<_> = step
            .events
            .iter()
            .filter(|e| e.kind != EpisodeEventKind::Started)
            .map(|e| (e.kind, e.cause))
            .collect();
        prop_assert_eq!(events, vec![(EpisodeEventKind::InterventionStarted, cause)]);
    }

    /// After an e-stop, from wherever, nothing but landing under the e-stop until a reset.
    #[test]
    fn an_estop_holds_until_reset(
        config in random::config(),
        before in random::events(100),
        from_human in any::<bool>(),
        after in random::events(200),
    ) {
        let mut model = Model::new(config, 1_000_000 * MS);
        run(&mut model, before)?;
        let estop = if from_human {
            let sample = HumanSample { estop: true, ..pressing_everything() };
            Event::Human(sample, Received::Now)
        } else {
            Event::Other(Input::Estop)
        };
        model.step(Clock::Forward(MS), estop)?;
        for (clock, event) in after {
            if matches!(event, Event::Other(Input::EstopReset)) {
                continue;
            }
            let step = model.step(clock, event)?;
            prop_assert_eq!(model.arbiter.state(), State::EStop);
            if let Some(command) = step.command {
                prop_assert_eq!(
                    (command.mode, command.source),
                    (FlightMode::Landing, ControlSource::Estop)
                );
            }
        }
    }

    /// When the human falls silent, whatever else keeps talking, the vehicle ends up in the
    /// failsafe (or on the ground, or e-stopped) once the human timeout has passed.
    #[test]
    fn a_silent_human_means_failsafe(
        config in random::config(),
        before in random::events(100),
        others in prop::collection::vec(random::event(), 1..50),
    ) {
        let mut model = Model::new(config, 1_000_000 * MS);
        run(&mut model, before)?;
        prop_assume!(model.now_ns < u64::MAX / 2, "a clock that can still move");
        let config = config.sanitised();
        // The human's last sample was heard at the machine's time, which may lead `now_ns` by
        // up to `CLOCK_SLACK_NS` after a small step back: the timeout runs from there.
        let lead = model.clock_lead_ns();
        let silence = config.human_timeout_ns.div_ceil(others.len() as u64).max(1);
        for event in others.into_iter().filter(|e| !matches!(e, Event::Human(..))) {
            model.step(Clock::Forward(silence), event)?;
        }
        let wait = config.human_timeout_ns.saturating_add(lead);
        model.step(Clock::Forward(wait), Event::Other(Input::Tick))?;
        prop_assert!(matches!(
            model.arbiter.state(),
            State::Landed | State::EStop | State::Failsafe
        ));
    }
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config_with_cases(500))]

    /// A link failsafe (the human silent, or the vehicle's link lost) from a flying rollout;
    /// then both links talk steadily, the human with centred sticks (deadman or not), the
    /// policy talking or its peer lost (it does not matter). The failsafe ends by
    /// `links_restored` on the first step they have been fresh for `link_recover_ns` (the model
    /// checks: not before), to the ground if the vehicle says it is down, else to the human.
    #[test]
    fn a_link_failsafe_recovers_once_the_links_are_back(
        config in random::config(),
        recover in 0..3 * S / 2,
        lose_vehicle in any::<bool>(),
        landed in any::<bool>(),
        deadman in any::<bool>(),
        policy_talks in any::<bool>(),
        dts in prop::collection::vec(MS..10 * MS, 4..40),
    ) {
        let config = Config { link_recover_ns: recover, ..config };
        let mut model = flying_rollout(config)?;
        let config = config.sanitised();
        let step = if lose_vehicle {
            model.step(Clock::Forward(MS), Event::Other(Input::PeerLost(Peer::Vehicle)))?
        } else {
            model.step(Clock::Forward(config.human_timeout_ns), Event::Other(Input::Tick))?
        };
        let trigger = step.transition.map(|t| t.1);
        prop_assert!(
            matches!(trigger, Some(Trigger::HumanStale | Trigger::VehicleStale)),
            "entered by {:?}", trigger
        );
        prop_assert_eq!(model.arbiter.state(), State::Failsafe);
        let mode = if landed { FlightMode::Landed } else { FlightMode::Hover };
        let policy = if policy_talks {
            policy([0.2; 4])
        } else {
            Event::Other(Input::PeerLost(Peer::Policy))
        };
        let cycle = [
            vehicle(mode),
            human([0.0; 4], deadman, false),
            policy,
            Event::Other(Input::Tick),
        ];
        let talk_until = model.now_ns + recover + 100 * MS;
        let mut left = None;
        'talk: while model.now_ns < talk_until {
            for (i, event) in cycle.iter().enumerate() {
                let dt = dts[(i + model.now_ns as usize) % dts.len()];
                let step = model.step(Clock::Forward(dt), *event)?;
                if let Some(row) = step.transition {
                    left = Some(row);
                    break 'talk;
                }
                let fresh_for = model.links_fresh_for();
                prop_assert!(
                    fresh_for.is_none_or(|d| d < recover),
                    "still in the failsafe after {:?} ns of fresh links", fresh_for
                );
            }
        }
        let to = if landed { State::Landed } else { State::Repositioning };
        prop_assert_eq!(left, Some((State::Failsafe, Trigger::LinksRestored, to)));
    }
}

/// What the policy does in one round while the links talk in a stale policy's failsafe.
#[derive(Debug, Clone, Copy)]
enum PolicyMove {
    /// Answers now.
    Answer,
    /// A sample that was received longer than the timeout ago.
    Late,
    /// Silent for longer than its timeout (the links talking on).
    Silent,
    /// Answers after a gap longer than its timeout with no step inside it: only that answer's
    /// own step can tell.
    Gap,
    Lost,
    Alive,
}

fn policy_move() -> impl Strategy<Value = PolicyMove> {
    prop_oneof![
        4 => Just(PolicyMove::Answer),
        1 => Just(PolicyMove::Late),
        2 => Just(PolicyMove::Silent),
        2 => Just(PolicyMove::Gap),
        1 => Just(PolicyMove::Lost),
        1 => Just(PolicyMove::Alive),
    ]
}

/// A stale policy's failsafe leaves only by `links_restored` once the human, the vehicle and
/// the policy have all been fresh ≥ `link_recover_ns` (what the model counts, exactly the
/// machine's count in these worlds), on the first step they have; otherwise it stays.
fn policy_failsafe_step(
    model: &mut Model,
    recover: u64,
    dt: u64,
    event: Event,
) -> Result<Option<(State, Trigger, State)>, TestCaseError> {
    let step = model.step(Clock::Forward(dt), event)?;
    if let Some(row) = step.transition {
        prop_assert_eq!((row.0, row.1), (State::Failsafe, Trigger::LinksRestored));
        let fresh_for = model.all_fresh_for();
        prop_assert!(
            fresh_for.is_some_and(|d| d >= recover),
            "left a policy failsafe after {:?} ns of all three fresh",
            fresh_for
        );
        return Ok(Some(row));
    }
    let fresh_for = model.recovered_for();
    prop_assert!(
        fresh_for.is_none_or(|d| d < recover),
        "still in the failsafe after {:?} ns of all three fresh",
        fresh_for
    );
    Ok(None)
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config_with_cases(500))]

    /// A stale policy's failsafe (its output past the timeout while the human and the vehicle
    /// talk, or its peer lost) from a flying rollout. The links talk steadily (deadman or not,
    /// centred sticks) while the policy answers, falls silent past its timeout, answers after a
    /// gap no step fell inside, sends late samples, is lost or alive again, at random:
    /// `links_restored` happens only once all three have been fresh for `link_recover_ns`, and
    /// on the first step they have. Then the policy answers steadily, and the failsafe ends —
    /// to the ground if the vehicle says it is down, else to the human, never to the policy.
    #[test]
    fn a_policy_failsafe_recovers_once_all_three_are_back(
        config in random::config(),
        recover in 0..3 * S / 2,
        lose_policy in any::<bool>(),
        landed in any::<bool>(),
        deadman in any::<bool>(),
        moves in prop::collection::vec(policy_move(), 0..60),
        dts in prop::collection::vec(MS..10 * MS, 4..40),
    ) {
        let config = Config { link_recover_ns: recover, ..config };
        policy_failsafe_recovers(config, lose_policy, landed, deadman, &moves, &dts)?;
    }
}

/// The body of `a_policy_failsafe_recovers_once_all_three_are_back`.
fn policy_failsafe_recovers(
    config: Config,
    lose_policy: bool,
    landed: bool,
    deadman: bool,
    moves: &[PolicyMove],
    dts: &[u64],
) -> Result<(), TestCaseError> {
    let recover = config.link_recover_ns;
    let mut model = flying_rollout(config)?;
    let config = config.sanitised();
    let timeout = config.policy_timeout_ns;
    let mut entered = None;
    if lose_policy {
        let step = model.step(
            Clock::Forward(MS),
            Event::Other(Input::PeerLost(Peer::Policy)),
        )?;
        entered = step.transition;
    } else {
        let calm = [vehicle(FlightMode::Velocity), human([0.0; 4], true, false)];
        'wait: for _ in 0..1_000 {
            for event in calm {
                let step = model.step(Clock::Forward(5 * MS), event)?;
                if step.transition.is_some() {
                    entered = step.transition;
                    break 'wait;
                }
            }
        }
    }
    let row = (State::Autonomous, Trigger::PolicyStale, State::Failsafe);
    prop_assert_eq!(entered, Some(row));

    let mode = if landed {
        FlightMode::Landed
    } else {
        FlightMode::Hover
    };
    let links = [vehicle(mode), human([0.0; 4], deadman, false)];
    let mut i = 0usize;
    let mut dt = || {
        i += 1;
        dts[i % dts.len()]
    };
    let mut left = None;
    'random: for &policy_move in moves {
        let policy_event = match policy_move {
            PolicyMove::Answer => Some(policy([0.2; 4])),
            PolicyMove::Late => {
                let late = Received::Ago(timeout + 1);
                Some(Event::Policy(policy_sample([0.2; 4]), late))
            }
            PolicyMove::Silent => None,
            PolicyMove::Gap => {
                left = policy_failsafe_step(&mut model, recover, timeout + 1, policy([0.2; 4]))?;
                if left.is_some() {
                    break 'random;
                }
                None
            }
            PolicyMove::Lost => Some(Event::Other(Input::PeerLost(Peer::Policy))),
            PolicyMove::Alive => Some(Event::Other(Input::PeerAlive(Peer::Policy))),
        };
        let until = match policy_move {
            PolicyMove::Silent => model.now_ns + timeout + 1,
            _ => model.now_ns,
        };
        loop {
            for event in links
                .into_iter()
                .chain(policy_event)
                .chain([Event::Other(Input::Tick)])
            {
                left = policy_failsafe_step(&mut model, recover, dt(), event)?;
                if left.is_some() {
                    break 'random;
                }
            }
            if model.now_ns > until {
                break;
            }
        }
    }
    if left.is_none() {
        let steady = [
            links[0],
            links[1],
            policy([0.2; 4]),
            Event::Other(Input::Tick),
        ];
        let talk_until = model.now_ns + recover + 100 * MS;
        'steady: while model.now_ns < talk_until {
            for event in steady {
                left = policy_failsafe_step(&mut model, recover, dt(), event)?;
                if left.is_some() {
                    break 'steady;
                }
            }
        }
    }
    let to = if landed {
        State::Landed
    } else {
        State::Repositioning
    };
    prop_assert_eq!(left, Some((State::Failsafe, Trigger::LinksRestored, to)));
    prop_assert_eq!(model.arbiter.episode(), None);
    Ok(())
}

fn pressing_everything() -> HumanSample {
    HumanSample {
        received_ns: 0,
        stamp_ns: 0,
        axes: [0.5, f32::NAN, 0.0, 0.0],
        deadman: true,
        estop: false,
        start: true,
        end: false,
    }
}

/// The random worlds reach every row of the table, so the properties above test them all.
#[test]
fn random_worlds_reach_every_transition() {
    let rng = TestRng::deterministic_rng(RngAlgorithm::XorShift);
    let mut runner = TestRunner::new_with_rng(hitl_testkit::proptest_config_with_cases(1), rng);
    let strategy = (random::config(), random::events(200));
    let mut rows = HashSet::new();
    for _ in 0..3_000 {
        let (config, events) = strategy.new_tree(&mut runner).expect("a case").current();
        let mut model = Model::new(config, 1_000_000 * MS);
        for (clock, event) in events {
            model.step(clock, event).expect("invariants hold");
        }
        rows.extend(model.rows);
    }
    let missing: Vec<_> = TRANSITIONS.iter().filter(|r| !rows.contains(r)).collect();
    assert!(missing.is_empty(), "never reached: {missing:?}");
}
