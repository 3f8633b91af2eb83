//! A scripted world around the arbiter for the example tests: a clock, a controller that keeps
//! its stick and deadman positions between samples, a vehicle and a policy that keep talking.

#![allow(dead_code)] // each test file uses part of it

use hitl_op_arbiter::{Arbiter, Config, HumanSample, Input, PolicySample, State, Step};
use hitl_schemas::{EpisodeKind, FlightMode, VehicleCommand};

pub const MS: u64 = 1_000_000;

pub fn config(kind: EpisodeKind) -> Config {
    Config {
        episode_kind: kind,
        ..Config::default()
    }
}

pub struct World {
    pub arbiter: Arbiter,
    pub now_ns: u64,
    /// The controller as the human holds it; `start`/`end` go back up after one sample.
    pub human: HumanSample,
    pub vehicle_mode: FlightMode,
    /// The episode the vehicle says it was reset for.
    pub vehicle_episode: u64,
    pub policy_axes: [f32; 4],
    /// When the vehicle and the policy last talked.
    pub vehicle_at_ns: u64,
    pub policy_at_ns: u64,
    /// Which peers [`World::keep_alive`] keeps talking.
    pub vehicle_alive: bool,
    pub policy_alive: bool,
}

impl World {
    /// A world whose clock starts at 100 s.
    pub fn new(config: Config) -> World {
        let now_ns = 100_000 * MS;
        World {
            arbiter: Arbiter::new(config, now_ns),
            now_ns,
            human: HumanSample {
                received_ns: 0,
                stamp_ns: 0,
                axes: [0.0; 4],
                deadman: false,
                estop: false,
                start: false,
                end: false,
            },
            vehicle_mode: FlightMode::Landed,
            vehicle_episode: 0,
            policy_axes: [0.0; 4],
            vehicle_at_ns: 0,
            policy_at_ns: 0,
            vehicle_alive: true,
            policy_alive: false,
        }
    }

    pub fn state(&self) -> State {
        self.arbiter.state()
    }

    pub fn wait(&mut self, dt_ns: u64) {
        self.now_ns += dt_ns;
    }

    /// Every input arrives 10 ms after the last one.
    pub fn send(&mut self, input: Input) -> Step {
        self.now_ns += 10 * MS;
        self.arbiter.step(self.now_ns, input)
    }

    pub fn tick(&mut self) -> Step {
        self.send(Input::Tick)
    }

    pub fn send_human(&mut self) -> Step {
        let at = self.now_ns + 10 * MS;
        self.human.received_ns = at;
        self.human.stamp_ns = at - MS;
        let step = self.send(Input::Human(self.human));
        self.human.start = false;
        self.human.end = false;
        step
    }

    pub fn sticks(&mut self, axes: [f32; 4]) -> Step {
        self.human.axes = axes;
        self.send_human()
    }

    pub fn deadman(&mut self, held: bool) -> Step {
        self.human.deadman = held;
        self.send_human()
    }

    pub fn press_start(&mut self) -> Step {
        self.human.start = true;
        self.send_human()
    }

    pub fn press_end(&mut self) -> Step {
        self.human.end = true;
        self.send_human()
    }

    pub fn human_estop(&mut self, held: bool) -> Step {
        self.human.estop = held;
        self.send_human()
    }

    pub fn vehicle(&mut self, mode: FlightMode) -> Step {
        self.vehicle_mode = mode;
        self.vehicle_at_ns = self.now_ns + 10 * MS;
        self.send(Input::Vehicle {
            received_ns: self.vehicle_at_ns,
            mode,
            episode_id: self.vehicle_episode,
        })
    }

    pub fn policy(&mut self, axes: [f32; 4]) -> Step {
        self.policy_axes = axes;
        self.policy_alive = true;
        let at = self.now_ns + 10 * MS;
        self.policy_at_ns = at;
        self.send(Input::Policy(PolicySample {
            received_ns: at,
            axes,
        }))
    }

    /// One round of every live peer talking, then a tick; the steps that made a transition.
    pub fn keep_alive(&mut self) -> Vec<Step> {
        let steps = self.keep_alive_steps();
        steps
            .into_iter()
            .filter(|s| s.transition.is_some())
            .collect()
    }

    /// One round of every live peer talking, then a tick; all its steps.
    pub fn keep_alive_steps(&mut self) -> Vec<Step> {
        let mut steps = vec![self.send_human()];
        if self.vehicle_alive {
            steps.push(self.vehicle(self.vehicle_mode));
        }
        if self.policy_alive {
            steps.push(self.policy(self.policy_axes));
        }
        steps.push(self.tick());
        steps
    }

    /// Keeps the live peers talking until a step makes a transition (at most 20 s), and
    /// returns that step.
    pub fn until_transition(&mut self) -> Step {
        let deadline = self.now_ns + 20_000 * MS;
        while self.now_ns < deadline {
            if let Some(step) = self.keep_alive().into_iter().next() {
                return step;
            }
        }
        panic!("no transition within 20 s (in {:?})", self.state());
    }

    /// Keeps the live peers talking for `dt_ns`; the transitions on the way.
    pub fn run_for(&mut self, dt_ns: u64) -> Vec<Step> {
        let steps = self.run_steps(dt_ns);
        steps
            .into_iter()
            .filter(|s| s.transition.is_some())
            .collect()
    }

    /// Keeps the live peers talking for `dt_ns`; all the steps.
    pub fn run_steps(&mut self, dt_ns: u64) -> Vec<Step> {
        let until = self.now_ns + dt_ns;
        let mut steps = Vec::new();
        while self.now_ns < until {
            steps.extend(self.keep_alive_steps());
        }
        steps
    }

    /// Nobody talks for `dt_ns`, then a tick.
    pub fn silence(&mut self, dt_ns: u64) -> Step {
        self.wait(dt_ns);
        self.tick()
    }

    pub fn current_episode(&self) -> u64 {
        self.arbiter.episode().map_or(0, |(id, _)| id)
    }

    /// The vehicle confirms it was reset for the running episode.
    pub fn confirm_episode(&mut self) -> Step {
        self.vehicle_episode = self.current_episode();
        self.vehicle(self.vehicle_mode)
    }
}

/// The command a step sent.
pub fn sent(step: &Step) -> &VehicleCommand {
    let Some(command) = &step.command else {
        panic!("no command");
    };
    command
}

pub fn expect(world: &World, state: State) {
    assert_eq!(world.state(), state, "expected {state:?}");
}

/// Landed on the ground, both links up.
pub fn landed(config: Config) -> World {
    let mut world = World::new(config);
    world.send_human();
    world.vehicle(FlightMode::Landed);
    expect(&world, State::Landed);
    world
}

/// The vehicle hovers and the human flies it, between episodes.
pub fn repositioning(config: Config) -> World {
    let mut world = World::new(config);
    world.send_human();
    world.vehicle(FlightMode::Hover);
    expect(&world, State::Repositioning);
    world
}

/// Asked to take off after the human pressed start.
pub fn taking_off(config: Config) -> World {
    let mut world = landed(config);
    world.press_start();
    expect(&world, State::TakingOff);
    world
}

/// An episode the human flies (deadman released).
pub fn manual(config: Config) -> World {
    let mut world = repositioning(config);
    world.press_start();
    world.confirm_episode();
    expect(&world, State::Manual);
    world
}

/// A rollout the policy flies.
pub fn autonomous() -> World {
    let mut world = repositioning(config(EpisodeKind::Rollout));
    world.policy([0.5, 0.0, 0.0, -0.5]);
    world.deadman(true);
    world.press_start();
    world.confirm_episode();
    expect(&world, State::Autonomous);
    world
}

/// Just after the human ended an episode.
pub fn episode_end(config: Config) -> World {
    let mut world = manual(config);
    world.press_end();
    expect(&world, State::EpisodeEnd);
    world
}

/// Back between episodes, the last episode's data not saved yet.
pub fn after_unsaved_episode(config: Config) -> World {
    let mut world = episode_end(config);
    world.run_for(600 * MS);
    expect(&world, State::Repositioning);
    world
}

/// Landing while the last episode's data is being saved; the next one is pending.
pub fn sleeping(config: Config) -> World {
    let mut world = after_unsaved_episode(config);
    world.press_start();
    expect(&world, State::Sleep);
    world.vehicle(FlightMode::Landed);
    world
}

/// Lost the human, hovering.
pub fn failsafe(config: Config) -> World {
    let mut world = manual(config);
    world.silence(200 * MS);
    expect(&world, State::Failsafe);
    world
}
