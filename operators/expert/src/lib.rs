//! `expert`: a scripted human (the thesis's DummyJoystick proxy, §3.4.2). It flies to the tag
//! from ground truth the way a person does — reacting late, pushing sticks all-or-nothing
//! (`sgn(a)·0.5`, §5.2.6), misjudging a little — and reports `HumanInput` exactly as a gamepad
//! would, so whatever listens treats it as a person. In a rollout it holds the deadman and
//! takes over when the policy drifts (`supervisor`), as the thesis's pilots did. Ground truth
//! it cannot make sense of (non-finite, absurdly far, not a rotation, stamped in the future) is
//! dropped and counted; whatever arrives, its sticks are finite.

mod error;
mod gaze;
mod human;
mod params;
mod pilot;
mod route;
mod supervisor;

use std::path::Path;

use hitl_schemas::{EpisodeEvent, EpisodeKind, FilteredGaze, Gaze, HumanInput, Pose};
use hitl_sdk::{
    keys, now_ns, Events, In, LiveParams, Node, NodeError, Operator, Optional, Out, Output,
    ParamsError, PortSpec, Rejects, Request,
};
use schemars::JsonSchema;
use serde::Deserialize;

pub use error::ExpertError;
pub use gaze::{GazeConfig, Gazer, WatchedCamera};
pub use human::{Absurd, ScriptedHuman};
pub use params::{Config, Settings};
pub use pilot::{bearing, decide, decide_around, Situation, Sticks, Style};
pub use route::{Detour, Router};
pub use supervisor::{Supervisor, Thresholds};

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Stick updates per second (a gamepad reports at about this rate).
    pub rate_hz: f64,
    /// The pilot acts on what it saw this long ago (seconds).
    pub reaction_s: f64,
    /// Stick deflection when pushed (the thesis's gain value GV).
    pub gain: f32,
    /// Misjudged bearing, standard deviation in degrees.
    pub bearing_noise_deg: f64,
    /// Misjudged sideways offset, standard deviation in metres.
    pub lateral_noise_m: f64,
    /// Turn when the tag is more than this far off the nose.
    pub yaw_deadband_deg: f64,
    /// Fly forward only while the tag is within this angle of the nose.
    pub forward_cone_deg: f64,
    /// Slide sideways when more than this far off the tag's axis.
    pub lateral_deadband_m: f64,
    /// In rollouts: hold the deadman so the policy flies, and take over when it drifts.
    /// `false`: hold the deadman and never take over (a pilot who only watches).
    pub supervise: bool,
    /// In rollouts: take over when the tag is further than this off the nose (degrees).
    pub takeover_bearing_deg: f64,
    /// Hand back once the tag is within this of the nose (degrees) …
    pub handback_bearing_deg: f64,
    /// … for this long (seconds).
    pub handback_s: f64,
    /// In rollouts: take over when an obstacle (input `obstacle`) is closer than this (metres),
    /// and hand back only once further.
    pub takeover_obstacle_m: f64,
    /// When flying: keep this far (metres) from obstacles (input `obstacle`), going round one
    /// that stands between the vehicle and the tag. 0: fly straight as if there were none.
    pub clearance_m: f64,
    /// Seeds the misjudgement noise (and the scripted gaze).
    pub seed: u64,
    /// Scripted eye-tracker samples per second on output `gaze`, with the truth on
    /// `gaze_truth`; 0: no gaze.
    pub gaze_hz: f64,
    /// The camera the pilot watches (for where its gaze lands): the sim's `params.camera`.
    pub camera: WatchedCamera,
    /// Gaze noise per sample, standard deviation in normalised image units.
    pub gaze_noise: f64,
    /// Blinks per second (at random; each 0.1–0.3 s without a valid sample).
    pub blink_rate_hz: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            rate_hz: 30.0,
            reaction_s: 0.25,
            gain: 0.5,
            bearing_noise_deg: 1.5,
            lateral_noise_m: 0.05,
            yaw_deadband_deg: 4.0,
            forward_cone_deg: 20.0,
            lateral_deadband_m: 0.25,
            supervise: true,
            takeover_bearing_deg: 25.0,
            handback_bearing_deg: 8.0,
            handback_s: 0.5,
            takeover_obstacle_m: 0.6,
            clearance_m: 0.7,
            seed: 0,
            gaze_hz: 0.0,
            camera: WatchedCamera::default(),
            gaze_noise: 0.003,
            blink_rate_hz: 0.25,
        }
    }
}

pub struct Expert;

const POSE: In<Pose> = In::every("pose");
const TARGET: In<Pose> = In::latest("target");
const EPISODE: In<EpisodeEvent, Optional> = In::every("episode").optional();
/// The nearest obstacle point (the sim's ground truth), for going round obstacles and
/// supervising.
const OBSTACLE: In<Pose, Optional> = In::latest("obstacle").optional();
const HUMAN: Out<HumanInput> = Out::new("human");
/// What an eye tracker on the pilot would report, and the truth about each sample.
const GAZE: Out<Gaze> = Out::new("gaze");
const GAZE_TRUTH: Out<FilteredGaze> = Out::new("gaze_truth");

/// The params `hitl-flow param set` may change while it flies: its gains and deadbands, and when
/// it takes over and hands back. Not the stick rate, reaction time, noise or seed.
const LIVE: &[&str] = &[
    "gain",
    "yaw_deadband_deg",
    "forward_cone_deg",
    "lateral_deadband_m",
    "supervise",
    "takeover_bearing_deg",
    "handback_bearing_deg",
    "handback_s",
    "takeover_obstacle_m",
];

enum Event {
    SetParam(Request),
    Episode(EpisodeEvent),
    Pose(Pose),
    Target(Pose),
    Obstacle(Pose),
    Stick,
    Look,
}

impl Operator for Expert {
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Follows;
    const KIND: &'static str = "expert";
    const SUMMARY: &'static str =
        "scripted human pilot: flies demonstrations and supervises rollouts from ground truth, with delay, quantised sticks, noise";
    type Params = Params;
    type Config = Settings;
    const CONTROL_PATH: bool = true;

    fn inputs() -> Vec<PortSpec> {
        vec![POSE.spec(), TARGET.spec(), EPISODE.spec(), OBSTACLE.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![HUMAN.spec(), GAZE.spec(), GAZE_TRUTH.spec()]
    }

    /// Every range and consistency rule of the params (`params.rs`).
    fn configure(params: Params, _base: &Path) -> Result<Settings, ParamsError> {
        params::settings(&params)
    }

    fn run(node: Node, settings: Settings) -> Result<(), NodeError> {
        let Settings {
            pilot: config,
            stick_period,
            gaze,
        } = settings;
        let live = LiveParams::new(&node, LIVE, Self::configure);
        let mut events = node.events::<Event>();
        events.control(keys::PARAM_SET, Event::SetParam)?;
        let episodes = events.on_if_wired(EPISODE, Event::Episode)?;
        events.on(POSE, Event::Pose)?;
        events.on(TARGET, Event::Target)?;
        events.on_if_wired(OBSTACLE, Event::Obstacle)?;
        events.timer(stick_period, || Event::Stick)?;
        let eyes = match gaze {
            Some((period, config)) => {
                events.timer(period, || Event::Look)?;
                let gazer = Gazer::new(&config)
                    .ok_or_else(|| NodeError::operator(ExpertError::GazeNoise(config.noise)))?;
                Some(Eyes {
                    gazer,
                    period_ns: u64::try_from(period.as_nanos()).unwrap_or(u64::MAX),
                    gaze: node.output_for(GAZE)?,
                    truth: node.output_for(GAZE_TRUTH)?,
                })
            }
            None => None,
        };
        // Without episode events the pilot simply flies; with them, it flies each episode the
        // way its kind asks and keeps its hands off between episodes.
        let flying = (!episodes).then_some(EpisodeKind::Demonstration);
        let mut pilot = Pilot {
            human: ScriptedHuman::new(&config, flying).map_err(NodeError::operator)?,
            human_out: node.output_for(HUMAN)?,
            eyes,
            rejects: Rejects::default(),
            live,
        };
        let served = pilot.serve(&mut events);
        if let Some(summary) = pilot.rejects.summary() {
            tracing::warn!("{summary}");
        }
        served
    }
}

/// The scripted gaze and where it goes.
struct Eyes {
    gazer: Gazer,
    period_ns: u64,
    gaze: Output<Gaze>,
    truth: Output<FilteredGaze>,
}

/// The operator's state: the pilot, its eyes, its outputs.
struct Pilot {
    human: ScriptedHuman,
    human_out: Output<HumanInput>,
    eyes: Option<Eyes>,
    rejects: Rejects,
    live: LiveParams<Params, Settings>,
}

impl Pilot {
    /// Every input into the pilot (absurd ones counted in `rejects`), its sticks out on every
    /// tick, its gaze on every look.
    fn serve(&mut self, events: &mut Events<Event>) -> Result<(), NodeError> {
        while let Some(event) = events.next() {
            let human = &mut self.human;
            let refused = match event.value {
                Event::SetParam(request) => {
                    if let Some(settings) = self.live.set(request) {
                        human.retune(&settings.pilot);
                    }
                    Ok(())
                }
                Event::Episode(e) => {
                    human.episode(&e);
                    Ok(())
                }
                Event::Pose(pose) => {
                    let accepted = human.pose(pose.clone(), event.received_ns);
                    if let (Ok(()), Some(eyes)) = (&accepted, &mut self.eyes) {
                        eyes.gazer.pose(&pose);
                    }
                    accepted.map_err(|e| (POSE.name(), e))
                }
                Event::Target(t) => {
                    let accepted = human.target(t.clone());
                    if let (Ok(()), Some(eyes)) = (&accepted, &mut self.eyes) {
                        eyes.gazer.target(&t);
                    }
                    accepted.map_err(|e| (TARGET.name(), e))
                }
                Event::Obstacle(o) => {
                    let accepted = human.obstacle(o.clone());
                    if let (Ok(()), Some(eyes)) = (&accepted, &mut self.eyes) {
                        eyes.gazer.obstacle(&o);
                    }
                    accepted.map_err(|e| (OBSTACLE.name(), e))
                }
                Event::Stick => {
                    self.human_out.send(human.tick(now_ns()))?;
                    Ok(())
                }
                Event::Look => {
                    if let Some(eyes) = &mut self.eyes {
                        for (gaze, truth) in eyes.gazer.due(now_ns(), eyes.period_ns) {
                            eyes.gaze.send(gaze)?;
                            eyes.truth.send(truth)?;
                        }
                    }
                    Ok(())
                }
            };
            if let Err((input, why)) = refused {
                self.rejects.reject(input, why);
            }
        }
        Ok(())
    }
}
