//! One scripted scenario per row of `TRANSITIONS`: each drives the arbiter into the row's
//! `from` state, fires the trigger, and checks the step makes exactly that transition and
//! sends a command at once.

mod common;

use common::*;
use hitl_op_arbiter::{Input, Peer, State, Step, Trigger, TRANSITIONS};
use hitl_schemas::{EpisodeKind, FlightMode, TaskOutcome};

const DEMO: EpisodeKind = EpisodeKind::Demonstration;
const ROLLOUT: EpisodeKind = EpisodeKind::Rollout;

fn auto(kind: EpisodeKind) -> hitl_op_arbiter::Config {
    hitl_op_arbiter::Config {
        auto_start_after_ns: Some(100 * MS),
        ..config(kind)
    }
}

/// A world in `from`, ready for the trigger (`kind` decides where an episode starts).
fn world_in(from: State, kind: EpisodeKind) -> World {
    match from {
        State::Landed => landed(config(kind)),
        State::TakingOff => taking_off(config(kind)),
        State::Manual => manual(config(kind)),
        State::Autonomous => autonomous(),
        State::EpisodeEnd => episode_end(config(kind)),
        State::Repositioning => repositioning(config(kind)),
        State::Sleep => sleeping(config(kind)),
        State::Failsafe => failsafe(config(kind)),
        State::EStop => {
            let mut world = landed(config(kind));
            world.send(Input::Estop);
            world
        }
    }
}

/// Keeps the human talking (and the policy, in a rollout) but not the vehicle.
fn lose_vehicle(world: &mut World) -> Step {
    world.vehicle_alive = false;
    world.until_transition()
}

/// Drives the machine through `row` and returns the step that made it.
fn scenario(row: (State, Trigger, State)) -> Step {
    use State::*;
    use Trigger::*;
    match row {
        (Landed, StartPressed, TakingOff) => landed(config(DEMO)).press_start(),
        (Landed, AutoStart, TakingOff) => landed(auto(DEMO)).until_transition(),
        (Landed, VehicleAirborneWhileLanded, Repositioning) => {
            landed(config(DEMO)).vehicle(FlightMode::Hover)
        }
        (TakingOff, Airborne, Repositioning) => taking_off(config(DEMO)).vehicle(FlightMode::Hover),
        (TakingOff, Airborne, Manual) => {
            let mut world = sleeping(config(DEMO));
            world.send(Input::Saved { episode_id: 1 });
            expect(&world, TakingOff);
            world.vehicle(FlightMode::TakingOff);
            world.vehicle(FlightMode::Hover)
        }
        (TakingOff, Airborne, Autonomous) => {
            let mut world = autonomous();
            world.press_end();
            world.run_for(600 * MS);
            world.press_start();
            expect(&world, Sleep);
            world.send(Input::Saved { episode_id: 1 });
            expect(&world, TakingOff);
            world.vehicle(FlightMode::Hover)
        }
        (from, HumanStale, Failsafe) => world_in(from, ROLLOUT).silence(200 * MS),
        (from, VehicleStale, Failsafe) if from != EpisodeEnd => {
            lose_vehicle(&mut world_in(from, ROLLOUT))
        }
        (EpisodeEnd, VehicleStale, Failsafe) => {
            let long_hold = hitl_op_arbiter::Config {
                end_hold_ns: 10_000 * MS,
                ..config(DEMO)
            };
            lose_vehicle(&mut episode_end(long_hold))
        }
        (from, Estop, EStop) if from == Autonomous || from == Failsafe => {
            world_in(from, ROLLOUT).send(Input::Estop)
        }
        (from, Estop, EStop) => world_in(from, ROLLOUT).human_estop(true),
        (Manual, DeadmanHeld, Autonomous) => {
            let mut world = manual(config(ROLLOUT));
            world.policy([0.2; 4]);
            world.deadman(true)
        }
        (from, TaskEnded, EpisodeEnd) => {
            let mut world = world_in(from, ROLLOUT);
            let episode_id = world.current_episode();
            let outcome = TaskOutcome::Success;
            world.send(Input::Task {
                episode_id,
                outcome,
            })
        }
        (from, EndPressed, EpisodeEnd) => world_in(from, ROLLOUT).press_end(),
        (Autonomous, DeadmanReleased, Manual) => autonomous().deadman(false),
        (Autonomous, StickOverride, Manual) => autonomous().sticks([0.0, -0.31, 0.0, 0.0]),
        (Autonomous, PolicyStale, Failsafe) => {
            let mut world = autonomous();
            world.policy_alive = false;
            world.until_transition()
        }
        (EpisodeEnd, EndHoldElapsed, Repositioning) => episode_end(config(DEMO)).until_transition(),
        (EpisodeEnd, StickOverride, Repositioning) => {
            episode_end(config(DEMO)).sticks([0.0, 0.0, 0.9, 0.0])
        }
        (Repositioning, StartPressed, Manual) => repositioning(config(ROLLOUT)).press_start(),
        (Repositioning, StartPressed, Autonomous) => {
            let mut world = repositioning(config(ROLLOUT));
            world.policy([0.0; 4]);
            world.deadman(true);
            world.press_start()
        }
        (Repositioning, AutoStart, Manual) => repositioning(auto(ROLLOUT)).until_transition(),
        (Repositioning, AutoStart, Autonomous) => {
            let mut world = repositioning(auto(ROLLOUT));
            world.policy([0.0; 4]);
            world.human.deadman = true;
            world.until_transition()
        }
        (Repositioning, NotSaved, Sleep) => after_unsaved_episode(config(DEMO)).press_start(),
        (Sleep, Saved, TakingOff) => sleeping(config(DEMO)).send(Input::Saved { episode_id: 1 }),
        // No acknowledgement at all: the default 10 s after the episode's end.
        (Sleep, SaveTimedOut, TakingOff) => sleeping(config(DEMO)).until_transition(),
        (Failsafe, HumanTookOver, Repositioning) => {
            let mut world = failsafe(config(DEMO));
            world.vehicle(FlightMode::Hover);
            world.sticks([0.5, 0.0, 0.0, 0.0])
        }
        (Failsafe, HumanTookOver, Landed) => {
            let mut world = failsafe(config(DEMO));
            world.vehicle(FlightMode::Landed);
            world.sticks([0.0, 0.0, 0.0, -1.0])
        }
        (Failsafe, LinksRestored, Repositioning) => {
            // Lost the human; the human (centred sticks) and the hovering vehicle talk again.
            let mut world = failsafe(config(DEMO));
            world.vehicle(FlightMode::Hover);
            world.until_transition()
        }
        (Failsafe, LinksRestored, Landed) => {
            let mut world = failsafe(config(DEMO));
            world.vehicle(FlightMode::Landed);
            world.until_transition()
        }
        (EStop, EstopReset, Landed) => {
            let mut world = landed(config(DEMO));
            world.human_estop(true);
            world.human_estop(false);
            world.send(Input::EstopReset)
        }
        (EStop, EstopReset, Repositioning) => {
            let mut world = repositioning(config(DEMO));
            world.send(Input::Estop);
            world.send_human();
            world.send(Input::EstopReset)
        }
        _ => panic!("no scenario for {row:?}"),
    }
}

#[test]
fn every_row_happens_as_listed() {
    for &row in TRANSITIONS {
        let step = scenario(row);
        assert_eq!(step.transition, Some(row), "scenario for {row:?}");
        let command = step
            .command
            .unwrap_or_else(|| panic!("{row:?} sent no command"));
        assert_ne!(command.source, hitl_schemas::ControlSource::None);
    }
}

#[test]
fn the_setups_are_in_the_states_they_claim() {
    for from in State::ALL {
        assert_eq!(world_in(from, ROLLOUT).state(), from);
    }
}

#[test]
fn no_transition_outside_the_table() {
    // Peers lost while landed and e-stopped change nothing.
    let mut world = landed(config(DEMO));
    for peer in [Peer::Human, Peer::Vehicle, Peer::Policy] {
        assert_eq!(world.send(Input::PeerLost(peer)).transition, None);
    }
    expect(&world, State::Landed);
    let mut world = world_in(State::EStop, DEMO);
    world.silence(10_000 * MS);
    world.sticks([1.0; 4]);
    world.press_start();
    expect(&world, State::EStop);
    // Saved while saving is not awaited, a task verdict for no episode.
    let mut world = repositioning(config(DEMO));
    world.send(Input::Saved { episode_id: 1 });
    let task = Input::Task {
        episode_id: 1,
        outcome: TaskOutcome::Collision,
    };
    assert_eq!(world.send(task).transition, None);
    expect(&world, State::Repositioning);
}
