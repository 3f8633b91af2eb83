//! `expert`: a scripted human (the thesis's DummyJoystick proxy, §3.4.2). It flies to the tag
//! from ground truth the way a person does — reacting late, pushing sticks all-or-nothing
//! (`sgn(a)·0.5`, §5.2.6), misjudging a little — and reports `HumanInput` exactly as a gamepad
//! would, so whatever listens treats it as a person. In a rollout it holds the deadman and
//! takes over when the policy drifts (`supervisor`), as the thesis's pilots did.

mod error;
mod params;
mod pilot;
mod supervisor;

use std::{collections::VecDeque, path::Path};

use hitl_runtime::{now_ns, sdk::ParamsError, Node, NodeError, Operator, PortSpec};
use hitl_schemas::{EpisodeEvent, EpisodeEventKind, EpisodeKind, Header, HumanInput, Pose};
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use schemars::JsonSchema;
use serde::Deserialize;

pub use error::ExpertError;
pub use params::Config;
pub use pilot::{bearing, decide, Situation, Sticks, Style};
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
    /// Seeds the misjudgement noise.
    pub seed: u64,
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
            seed: 0,
        }
    }
}

pub struct Expert;

enum Event {
    Episode(EpisodeEvent),
    Pose(Pose),
    Target(Pose),
    Obstacle(Pose),
    Stick,
}

impl Operator for Expert {
    const KIND: &'static str = "expert";
    const SUMMARY: &'static str =
        "scripted human pilot: flies demonstrations and supervises rollouts from ground truth, with delay, quantised sticks, noise";
    type Params = Params;
    const CONTROL_PATH: bool = true;

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::of::<Pose>("pose").every(),
            PortSpec::of::<Pose>("target"),
            PortSpec::of::<EpisodeEvent>("episode").every().optional(),
            // The nearest obstacle point (the sim's ground truth), for supervising.
            PortSpec::of::<Pose>("obstacle").optional(),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![PortSpec::of::<HumanInput>("human")]
    }

    /// Every range and consistency rule of the params (`params.rs`).
    fn check(params: &Params, _base: &Path) -> Result<(), ParamsError> {
        params::config(params).map(|_| ())
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        // The SDK ran the same check; this is where the settings come from.
        let (config, stick_period) = params::config(&params)?;
        let style = config.style;
        let noise = |field: &'static str, std: f64| {
            Normal::new(0.0, std)
                .map_err(|source| NodeError::operator(ExpertError::Noise { field, source }))
        };
        let bearing_noise = noise("bearing_noise_deg", config.bearing_noise_rad)?;
        let lateral_noise = noise("lateral_noise_m", config.lateral_noise_m)?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(config.seed);
        let reaction_ns = config.reaction_ns;
        let mut supervisor = Supervisor::new(config.thresholds);

        let mut events = node.events::<Event>();
        if node.has_input("episode") {
            events.input("episode", Event::Episode)?;
        }
        events.input("pose", Event::Pose)?;
        events.input("target", Event::Target)?;
        if node.has_input("obstacle") {
            events.input("obstacle", Event::Obstacle)?;
        }
        events.timer(stick_period, || Event::Stick)?;
        let mut human_out = node.output::<HumanInput>("human")?;

        let mut seen: VecDeque<Pose> = VecDeque::new();
        let mut target: Option<Pose> = None;
        let mut obstacle: Option<Pose> = None;
        // Without episode events the pilot simply flies; with them, it flies each episode the
        // way its kind asks and keeps its hands off between episodes.
        let mut episode: Option<EpisodeKind> =
            (!node.has_input("episode")).then_some(EpisodeKind::Demonstration);
        while let Some(event) = events.next() {
            match event.value {
                Event::Episode(e) => {
                    match e.kind {
                        EpisodeEventKind::Started => episode = Some(e.episode_kind),
                        EpisodeEventKind::Ended | EpisodeEventKind::Discarded => episode = None,
                        _ => continue,
                    }
                    supervisor.reset();
                    seen.clear();
                }
                Event::Pose(pose) => {
                    seen.push_back(pose);
                    // At most a few seconds of history, whatever the pose rate.
                    if seen.len() > 1000 {
                        seen.pop_front();
                    }
                }
                Event::Target(t) => target = Some(t),
                Event::Obstacle(o) => obstacle = Some(o),
                Event::Stick => {
                    // What the pilot perceives: the newest pose at least `reaction_s` old.
                    let now = now_ns();
                    let old_enough =
                        |p: &Pose| p.header.stamp_ns.saturating_add(reaction_ns) <= now;
                    while seen.len() > 1 && seen.get(1).is_some_and(old_enough) {
                        seen.pop_front();
                    }
                    let perceived_pose = seen.front().filter(|p| old_enough(p));
                    let obstacle_m = perceived_pose.zip(obstacle.as_ref()).map(|(p, o)| {
                        (Vector3::from(o.position_m) - Vector3::from(p.position_m)).norm()
                    });
                    let perceived = perceived_pose
                        .zip(target.as_ref())
                        .map(|(pose, target)| situation(pose, target));
                    let mut fly = |s: &Situation| {
                        let noise = (
                            bearing_noise.sample(&mut rng),
                            lateral_noise.sample(&mut rng),
                        );
                        decide(&style, s, noise)
                    };
                    let (sticks, deadman) = match (episode, perceived) {
                        (Some(EpisodeKind::Demonstration), Some(s)) => (fly(&s), false),
                        (Some(EpisodeKind::Rollout), Some(s)) => {
                            if config.supervise && supervisor.update(&s, obstacle_m, now) {
                                (fly(&s), false)
                            } else {
                                ([0.0; 3], true)
                            }
                        }
                        (Some(EpisodeKind::Rollout), None) => ([0.0; 3], true),
                        _ => ([0.0; 3], false),
                    };
                    human_out.send(HumanInput {
                        header: Header::default(),
                        axes: vec![sticks[0], sticks[1], 0.0, sticks[2]],
                        buttons: vec![],
                        deadman,
                        estop: false,
                    })?;
                }
            }
        }
        Ok(())
    }
}

fn situation(pose: &Pose, target: &Pose) -> Situation {
    let yaw_of = |q: [f64; 4]| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]))
            .euler_angles()
            .2
    };
    let facing = yaw_of(target.orientation);
    Situation {
        position: Vector3::from(pose.position_m),
        yaw: yaw_of(pose.orientation),
        tag_position: Vector3::from(target.position_m),
        tag_normal: Vector2::new(facing.cos(), facing.sin()),
    }
}
