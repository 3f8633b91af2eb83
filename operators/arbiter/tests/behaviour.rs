//! Examples of what the arbiter sends and records: commands per state, when commands go out,
//! episode and intervention events, control ticks.

mod common;

use common::*;
use hitl_op_arbiter::{Config, Input, Peer, SaveAck, State, Step, Trigger};
use hitl_schemas::{
    ControlSource, EpisodeEventKind, EpisodeKind, FlightMode, InterventionCause, TaskOutcome,
};

const DEMO: EpisodeKind = EpisodeKind::Demonstration;
const ROLLOUT: EpisodeKind = EpisodeKind::Rollout;

fn mode_source(step: &Step) -> (FlightMode, ControlSource) {
    let command = sent(step);
    (command.mode, command.source)
}

fn kinds(step: &Step) -> Vec<(EpisodeEventKind, InterventionCause)> {
    step.events.iter().map(|e| (e.kind, e.cause)).collect()
}

#[test]
fn each_state_commands_its_mode_and_source() {
    use ControlSource::*;
    use FlightMode::*;
    assert_eq!(mode_source(&landed(config(DEMO)).tick()), (Landed, Script));
    assert_eq!(
        mode_source(&taking_off(config(DEMO)).tick()),
        (TakingOff, Human)
    );
    let mut auto = World::new(Config {
        auto_start_after_ns: Some(0),
        ..config(DEMO)
    });
    auto.send_human();
    assert_eq!(mode_source(&auto.vehicle(Landed)), (TakingOff, Script));

    let mut world = manual(config(DEMO));
    let step = world.sticks([0.5, -1.0, 0.25, 1.0]);
    assert_eq!(mode_source(&step), (Velocity, Human));
    let v = sent(&step).velocity;
    let limits = Config::default().limits;
    assert_eq!(v.vx_m_s, 0.5 * limits.max_velocity_m_s[0]);
    assert_eq!(v.vy_m_s, -limits.max_velocity_m_s[1]);
    assert_eq!(v.vz_m_s, 0.25 * limits.max_velocity_m_s[2]);
    assert_eq!(v.yaw_rate_rad_s, limits.max_yaw_rate_rad_s);

    let mut world = autonomous();
    let step = world.tick();
    assert_eq!(mode_source(&step), (Velocity, Policy));
    assert_eq!(
        sent(&step).velocity.vx_m_s,
        0.5 * limits.max_velocity_m_s[0]
    );
    assert_eq!(
        sent(&step).velocity.yaw_rate_rad_s,
        -0.5 * limits.max_yaw_rate_rad_s
    );

    assert_eq!(
        mode_source(&episode_end(config(DEMO)).tick()),
        (Hover, Script)
    );
    assert_eq!(
        mode_source(&sleeping(config(DEMO)).tick()),
        (Landing, Script)
    );
    assert_eq!(
        mode_source(&repositioning(config(DEMO)).tick()),
        (Velocity, Human)
    );

    let mut world = failsafe(config(DEMO));
    assert_eq!(mode_source(&world.tick()), (Hover, Failsafe));
    world.wait(2_000 * MS);
    assert_eq!(mode_source(&world.tick()), (Landing, Failsafe));

    let mut world = landed(config(DEMO));
    assert_eq!(mode_source(&world.send(Input::Estop)), (Landing, Estop));
}

#[test]
fn commands_go_out_when_control_changes_not_only_on_ticks() {
    let mut world = manual(config(ROLLOUT));
    assert!(world.sticks([0.1, 0.0, 0.0, 0.0]).command.is_some());
    assert!(
        world.policy([0.3; 4]).command.is_none(),
        "the policy does not fly"
    );
    assert!(world.vehicle(FlightMode::Velocity).command.is_none());
    let tick = world.tick();
    assert!(tick.command.is_some() && tick.tick.is_some());
    assert!(world.sticks([0.0; 4]).command.is_some());

    // The deadman hands control to the policy on that input.
    let step = world.deadman(true);
    assert_eq!(sent(&step).source, ControlSource::Policy);
    assert!(world.policy([0.2; 4]).command.is_some(), "the policy flies");
    assert!(
        world.send_human().command.is_none(),
        "the human only watches"
    );
    let step = world.deadman(false);
    assert_eq!(sent(&step).source, ControlSource::Human);
}

#[test]
fn takeovers_are_interventions_and_a_stick_override_disarms_handback() {
    let mut world = autonomous();
    let step = world.deadman(false);
    assert_eq!(
        kinds(&step),
        [(
            EpisodeEventKind::InterventionStarted,
            InterventionCause::DeadmanRelease
        )]
    );
    let tick = world.tick().tick.expect("a tick");
    assert!(tick.intervention);
    assert_eq!(tick.intervention_cause, InterventionCause::DeadmanRelease);

    let step = world.deadman(true);
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::DeadmanHeld));
    assert_eq!(
        kinds(&step),
        [(
            EpisodeEventKind::InterventionEnded,
            InterventionCause::DeadmanRelease
        )]
    );
    assert!(!world.tick().tick.expect("a tick").intervention);

    let step = world.sticks([0.0, 0.0, -0.6, 0.0]);
    assert_eq!(
        kinds(&step),
        [(
            EpisodeEventKind::InterventionStarted,
            InterventionCause::StickOverride
        )]
    );
    // Centred sticks with the deadman still held do not give control back...
    world.sticks([0.0; 4]);
    world.run_for(300 * MS);
    expect(&world, State::Manual);
    // ...releasing and holding it again does.
    world.deadman(false);
    let step = world.deadman(true);
    assert_eq!(sent(&step).source, ControlSource::Policy);
}

#[test]
fn the_first_handback_of_a_rollout_is_no_intervention() {
    let mut world = manual(config(ROLLOUT));
    assert!(!world.tick().tick.expect("a tick").intervention);
    world.policy([0.0; 4]);
    let step = world.deadman(true);
    expect(&world, State::Autonomous);
    assert!(step.events.is_empty());
}

#[test]
fn a_demonstration_ignores_the_deadman_but_records_the_policy() {
    let mut world = manual(config(DEMO));
    world.policy([0.4, 0.0, 0.0, 0.0]);
    world.deadman(true);
    world.run_for(300 * MS);
    expect(&world, State::Manual);
    let tick = world.tick().tick.expect("a tick");
    assert_eq!(tick.source, ControlSource::Human);
    assert!(tick.policy_command.is_some() && tick.deadman && !tick.intervention);
    assert_eq!(tick.episode_kind, Some(DEMO));
}

#[test]
fn an_end_press_that_comes_with_a_takeover_ends_the_episode_next() {
    let mut world = autonomous();
    world.human.deadman = false;
    let step = world.press_end();
    assert_eq!(sent(&step).source, ControlSource::Human);
    expect(&world, State::Manual);
    let step = world.tick();
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::EndPressed));
    let ended = &step.events[0];
    assert_eq!(
        (ended.kind, ended.outcome),
        (EpisodeEventKind::Ended, TaskOutcome::Aborted)
    );
}

#[test]
fn episodes_start_with_their_kind_and_end_once_with_their_outcome() {
    let mut world = repositioning(config(ROLLOUT));
    let step = world.press_start();
    let started = &step.events[0];
    assert_eq!(
        (started.kind, started.episode_id, started.episode_kind),
        (EpisodeEventKind::Started, 1, ROLLOUT)
    );
    assert_eq!(world.arbiter.episode(), Some((1, ROLLOUT)));
    // Verdicts for another episode, or "still running", change nothing.
    for (episode_id, outcome) in [(2, TaskOutcome::Success), (1, TaskOutcome::Running)] {
        let step = world.send(Input::Task {
            episode_id,
            outcome,
        });
        assert!(step.transition.is_none() && step.events.is_empty());
    }
    let step = world.send(Input::Task {
        episode_id: 1,
        outcome: TaskOutcome::Collision,
    });
    let ended = &step.events[0];
    assert_eq!(
        (ended.kind, ended.outcome, ended.episode_id),
        (EpisodeEventKind::Ended, TaskOutcome::Collision, 1)
    );
    assert_eq!(world.arbiter.episode(), None);
    assert_eq!(world.tick().tick.expect("a tick").episode_id, 0);
    let step = world.send(Input::Task {
        episode_id: 1,
        outcome: TaskOutcome::Timeout,
    });
    assert!(step.events.is_empty(), "an episode ends once");

    // The next one has the next id once the last one is saved.
    world.run_for(600 * MS);
    world.send(Input::Saved { episode_id: 1 });
    let step = world.press_start();
    assert_eq!(step.events[0].episode_id, 2);
}

#[test]
fn failsafe_and_estop_abort_the_episode() {
    let mut world = manual(config(DEMO));
    let step = world.silence(200 * MS);
    assert_eq!(step.events[0].kind, EpisodeEventKind::Ended);
    assert_eq!(step.events[0].outcome, TaskOutcome::Aborted);

    let mut world = autonomous();
    let step = world.send(Input::Estop);
    assert_eq!(step.events[0].outcome, TaskOutcome::Aborted);

    let mut world = autonomous();
    let step = world.send(Input::PeerLost(Peer::Policy));
    assert_eq!(step.transition.map(|t| t.1), Some(Trigger::PolicyStale));
    let ended = &step.events[0];
    assert_eq!(
        (ended.kind, ended.cause),
        (EpisodeEventKind::Ended, InterventionCause::PolicyStale)
    );
}

/// How many `Started` of episode 1 the steps sent.
fn started_events(steps: Vec<Step>) -> usize {
    steps
        .iter()
        .flat_map(|s| &s.events)
        .filter(|e| e.kind == EpisodeEventKind::Started && e.episode_id == 1)
        .count()
}

#[test]
fn started_is_sent_again_until_the_vehicle_confirms() {
    let mut world = repositioning(config(DEMO));
    world.press_start();
    assert_eq!(
        started_events(world.run_steps(3_500 * MS)),
        3,
        "every second"
    );
    world.confirm_episode();
    let again = started_events(world.run_steps(3_000 * MS));
    assert_eq!(again, 0);
}

#[test]
fn where_a_task_judges_started_is_sent_again_until_it_reports_on_the_episode() {
    let judged = Config {
        task_confirms: true,
        ..config(DEMO)
    };
    let mut world = repositioning(judged);
    world.press_start();
    world.confirm_episode();
    assert_eq!(
        started_events(world.run_steps(2_500 * MS)),
        2,
        "the vehicle confirmed, the task did not: every second"
    );
    let status = |episode_id| Input::Task {
        episode_id,
        outcome: TaskOutcome::Running,
    };
    world.send(status(0));
    assert_eq!(
        started_events(world.run_steps(1_000 * MS)),
        1,
        "a report on another episode confirms nothing"
    );
    world.send(status(1));
    assert_eq!(started_events(world.run_steps(3_000 * MS)), 0);
    expect(&world, State::Manual);
}

#[test]
fn sleep_waits_for_the_save_and_a_delay_counts_as_one() {
    let mut world = sleeping(config(DEMO));
    world.send(Input::Saved { episode_id: 7 });
    world.run_for(3_000 * MS);
    expect(&world, State::Sleep);

    let delayed = Config {
        save_ack: SaveAck::Delay(2_000 * MS),
        ..config(DEMO)
    };
    let mut world = sleeping(delayed);
    let saved = world.until_transition();
    assert_eq!(saved.transition.map(|t| t.1), Some(Trigger::Saved));
    let mut world = after_unsaved_episode(delayed);
    world.run_for(2_000 * MS);
    world.press_start();
    expect(&world, State::Manual);
}

#[test]
fn control_ticks_carry_the_record() {
    let mut world = autonomous();
    let tick = world.tick().tick.expect("a tick");
    let next = world.tick().tick.expect("a tick");
    assert_eq!(next.tick_id, tick.tick_id + 1);
    assert_eq!(tick.state, "autonomous");
    assert_eq!((tick.episode_id, tick.episode_kind), (1, Some(ROLLOUT)));
    assert_eq!(tick.source, ControlSource::Policy);
    assert_eq!(Some(tick.executed_command), tick.policy_command);
    assert_eq!(tick.human_received_ns, world.human.received_ns);
    assert_eq!(tick.human_stamp_ns, world.human.stamp_ns);
    assert!(tick.deadman);

    let mut world = World::new(config(DEMO));
    let first = world.tick().tick.expect("a tick");
    assert_eq!((first.tick_id, first.state.as_str()), (0, "landed"));
    assert_eq!((first.episode_id, first.episode_kind), (0, None));
    assert_eq!(first.policy_command, None);
    assert_eq!(
        (first.command_seq, first.command_chain.hops.len()),
        (0, 0),
        "the shell's to fill: the SDK makes the chain as it sends"
    );
}
