//! `expert`: a scripted human (the thesis's DummyJoystick proxy, §3.4.2). It flies to the tag
//! from ground truth the way a person does — reacting late, pushing sticks all-or-nothing
//! (`sgn(a)·0.5`, §5.2.6), misjudging a little — and reports `HumanInput` exactly as a gamepad
//! would, so whatever listens treats it as a person. Until the arbiter exists it can also drive
//! the vehicle directly through `command`.

mod pilot;

use std::collections::VecDeque;

use hitl_runtime::{now_ns, Node, NodeError, Operator, PortSpec, Rate};
use hitl_schemas::{
    ControlSource, EpisodeEvent, EpisodeEventKind, FlightMode, Header, HumanInput, Pose,
    VehicleCommand, Velocity,
};
use nalgebra::{UnitQuaternion, Vector2, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use schemars::JsonSchema;
use serde::Deserialize;

pub use pilot::{decide, Situation, Sticks, Style};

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
    /// Full stick in m/s (forward, left, up) for `command`: the vehicle's limits.
    pub max_velocity_m_s: [f64; 3],
    /// Full yaw stick in degrees per second for `command`.
    pub max_yaw_rate_deg_s: f64,
    /// Holds the deadman (lets a policy fly when an arbiter is listening).
    pub deadman: bool,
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
            max_velocity_m_s: [1.5, 1.5, 1.0],
            max_yaw_rate_deg_s: 90.0,
            deadman: true,
            seed: 0,
        }
    }
}

pub struct Expert;

impl Operator for Expert {
    const KIND: &'static str = "expert";
    const SUMMARY: &'static str =
        "scripted human pilot: flies to the tag from ground truth with delay, quantised sticks, noise";
    type Params = Params;

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::of::<Pose>("pose"),
            PortSpec::of::<Pose>("target"),
            PortSpec::of::<EpisodeEvent>("episode").every().optional(),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![
            PortSpec::of::<HumanInput>("human"),
            PortSpec::of::<VehicleCommand>("command"),
        ]
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let style = Style {
            gain: params.gain,
            yaw_deadband: params.yaw_deadband_deg.to_radians(),
            forward_cone: params.forward_cone_deg.to_radians(),
            lateral_deadband: params.lateral_deadband_m,
        };
        let noise = |std: f64| {
            Normal::new(0.0, std.max(0.0))
                .map_err(|e| NodeError::Failed(format!("params: bad noise level {std}: {e}")))
        };
        let bearing_noise = noise(params.bearing_noise_deg.to_radians())?;
        let lateral_noise = noise(params.lateral_noise_m)?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(params.seed);
        let mut rate = Rate::new(params.rate_hz)
            .ok_or_else(|| NodeError::Failed("params.rate_hz: must be positive".into()))?;
        let reaction_ns = (params.reaction_s.max(0.0) * 1e9) as u64;

        let mut poses = node.input::<Pose>("pose")?;
        let mut targets = node.input::<Pose>("target")?;
        let mut episodes = node
            .has_input("episode")
            .then(|| node.input::<EpisodeEvent>("episode"))
            .transpose()?;
        let mut human_out = node.output::<HumanInput>("human")?;
        let mut command_out = node.output::<VehicleCommand>("command")?;

        let mut seen: VecDeque<Pose> = VecDeque::new();
        let mut target: Option<Pose> = None;
        // Fly from the start; hands off only between an episode's end and the next start.
        let mut flying = true;
        while node.is_running() {
            rate.sleep();
            if let Some(events) = episodes.as_mut() {
                while let Some(event) = events.try_recv()? {
                    // Hands off the sticks between episodes, as a person would while it resets.
                    match event.kind {
                        EpisodeEventKind::Started => flying = true,
                        EpisodeEventKind::Ended | EpisodeEventKind::Discarded => flying = false,
                        _ => continue,
                    }
                    seen.clear();
                }
            }
            while let Some(pose) = poses.try_recv()? {
                seen.push_back(pose);
            }
            if let Some(t) = targets.try_recv()? {
                target = Some(t);
            }
            // What the pilot perceives: the newest pose at least `reaction_s` old.
            let now = now_ns();
            while seen.len() > 1 && seen[1].header.stamp_ns + reaction_ns <= now {
                seen.pop_front();
            }
            let perceived = seen
                .front()
                .filter(|p| p.header.stamp_ns + reaction_ns <= now);
            let sticks = match (flying, perceived, &target) {
                (true, Some(pose), Some(target)) => decide(
                    &style,
                    &situation(pose, target),
                    (
                        bearing_noise.sample(&mut rng),
                        lateral_noise.sample(&mut rng),
                    ),
                ),
                _ => [0.0; 3],
            };
            human_out.send(HumanInput {
                header: Header::default(),
                axes: vec![sticks[0], sticks[1], 0.0, sticks[2]],
                buttons: vec![],
                deadman: params.deadman,
                estop: false,
            })?;
            command_out.send(VehicleCommand {
                header: Header::default(),
                mode: FlightMode::Velocity,
                velocity: Velocity {
                    vx_m_s: f64::from(sticks[0]) * params.max_velocity_m_s[0],
                    vy_m_s: f64::from(sticks[1]) * params.max_velocity_m_s[1],
                    vz_m_s: 0.0,
                    yaw_rate_rad_s: f64::from(sticks[2]) * params.max_yaw_rate_deg_s.to_radians(),
                },
                source: ControlSource::Human,
            })?;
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
