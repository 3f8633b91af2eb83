//! `sim`: a simulated quadrotor in a world with an AprilTag target (thesis §5.2.3's Go-To-Target
//! room). It takes velocity commands, renders what its forward camera sees, and reports IMU,
//! vehicle state and the ground-truth pose. Episodes reset on request to start poses drawn from
//! disjoint training and evaluation sets; a command watchdog hovers, then lands, a vehicle whose
//! commands stop. The `estop` control verb lands it in place and holds it until reset, commands
//! with a NaN or infinite component are refused, and a vehicle still airborne when the operator
//! is stopped lands before the operator exits. Ground truth (`pose`, and the tag's own pose as
//! `target`) is for metrics and the scripted human, never a policy input by default.

mod camera_loop;
pub mod collision;
mod error;
mod flight;
mod frames;
pub mod gate;
pub mod gusts;
mod pyflyt;
pub mod render;
pub mod spawn;
mod tag_pattern;
pub mod tag_view;
pub mod vehicle;
pub mod watchdog;
pub mod world;

mod run;
mod validate;

use std::path::{Path, PathBuf};

use hitl_schemas::{EpisodeEvent, Features, Image, Imu, Pose, VehicleCommand, VehicleState};
use hitl_sdk::{In, Node, NodeError, Operator, Optional, Out, ParamsError, PortSpec};
use schemars::JsonSchema;
use serde::Deserialize;
use validate::Config;

pub use error::SimError;
pub use hitl_pinhole::{Camera, CameraParams};
pub use pyflyt::{Engine, PyflytError, PyflytParams, Renderer};
pub use render::{ImageParams, Lighting, Scene};
pub use spawn::SpawnSet;
pub use tag_pattern::TagPattern;
pub use tag_view::{TagView, TagViewParams};
pub use world::World;

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// The world file (relative paths are relative to the dataflow file).
    pub world: PathBuf,
    /// What moves the vehicle and draws its camera: `builtin` (the sim's own), or
    /// `{ pyflyt: { python: ../.venv-pyflyt/bin/python } }` (PyFlyt on pybullet,
    /// docs/devices/pyflyt.md). Commands, the watchdog, the e-stop and episodes are the sim's
    /// own with either.
    #[serde(default)]
    pub engine: Engine,
    /// Which start poses episodes use: `train` or `eval` (never overlapping).
    #[serde(default = "default_spawn_set")]
    pub spawn_set: SpawnSet,
    /// Seeds start poses, lighting and noise: the same seed replays the same episodes.
    #[serde(default)]
    pub seed: u64,
    /// Pinhole intrinsics, resolution, frame rate and tilt (default 640×480, fx = fy = 500, 30 Hz).
    #[serde(default)]
    pub camera: CameraParams,
    /// Image degradations: blur_px, noise (grey levels), light_variation between episodes
    /// (default 0.7, 3 and 0.25; the builtin engine only).
    #[serde(default)]
    pub image: Option<ImageParams>,
    /// Publish the tag as the camera model sees it as `features`, at every camera frame, in the
    /// AprilTag operator's layout: margin_px (corners this far inside the frame), noise_px
    /// (each coordinate's error) and dropout (share of frames in view not reported); `{}` for
    /// the defaults 4, 0.11 and 0, the detector's own on the builtin engine's frames. Absent:
    /// `features` is not published (a flow's recording then has one Features topic, the
    /// detector's).
    #[serde(default)]
    pub features: Option<TagViewParams>,
    /// Draw the camera's frames (`image`). `false` draws none, and the camera's instants only
    /// time `features`: for flows that steer by the camera model (the builtin engine only).
    #[serde(default = "default_render")]
    pub render: bool,
    /// Physics steps per second.
    #[serde(default = "default_physics_hz")]
    pub physics_hz: f64,
    /// IMU samples per second.
    #[serde(default = "default_imu_hz")]
    pub imu_hz: f64,
    /// Vehicle state and ground-truth pose per second.
    #[serde(default = "default_state_hz")]
    pub state_hz: f64,
    /// No command for this long: hover.
    #[serde(default = "default_command_timeout")]
    pub command_timeout_s: f64,
    /// A command older than this when it arrives (its stamp, in the sim's clock through the
    /// sender's estimated clock offset) is not acted on, nor one that came already (the same
    /// stream and seq): a replay or a link that held commands back never moves the vehicle,
    /// nor feeds its watchdog.
    #[serde(default = "default_command_max_age")]
    pub command_max_age_s: f64,
    /// No command for this long: land.
    #[serde(default = "default_land_timeout")]
    pub land_timeout_s: f64,
    /// Stopped while airborne: keep stepping physics while the vehicle lands, at most this long
    /// (keep it under `hitl-flow up --grace`, 5 s by default, or the launcher kills it mid-air).
    #[serde(default = "default_stop_land_timeout")]
    pub stop_land_timeout_s: f64,
    /// Velocity random walk (m/s per √s), like gusts (default 0.05; the builtin engine only:
    /// PyFlyt has its own motor noise).
    #[serde(default)]
    pub process_noise_m_s: Option<f64>,
    /// Write every `write_every`-th frame here as PGM, with its pose and the tag's projected
    /// corners as JSON beside it (for offline checks).
    #[serde(default)]
    pub write_frames: Option<PathBuf>,
    /// With `write_frames`: write one frame in this many.
    #[serde(default = "default_write_every")]
    pub write_every: u32,
}

fn default_spawn_set() -> SpawnSet {
    SpawnSet::Eval
}
fn default_render() -> bool {
    true
}
fn default_physics_hz() -> f64 {
    200.0
}
fn default_imu_hz() -> f64 {
    100.0
}
fn default_state_hz() -> f64 {
    50.0
}
fn default_command_timeout() -> f64 {
    0.3
}
fn default_command_max_age() -> f64 {
    0.25
}
fn default_land_timeout() -> f64 {
    5.0
}
fn default_stop_land_timeout() -> f64 {
    4.5
}
impl Params {
    /// The image degradations, the defaults when the params do not say.
    pub(crate) fn image_params(&self) -> ImageParams {
        self.image.clone().unwrap_or_default()
    }
}

/// The builtin engine's velocity random walk when the params do not say (m/s per √s).
pub(crate) const DEFAULT_PROCESS_NOISE_M_S: f64 = 0.05;
fn default_write_every() -> u32 {
    30
}

pub struct Sim;

const COMMAND: In<VehicleCommand, Optional> = In::latest("command").optional();
const EPISODE: In<EpisodeEvent, Optional> = In::every("episode").optional();
const IMAGE: Out<Image> = Out::new("image");
const IMU: Out<Imu> = Out::new("imu");
const STATE: Out<VehicleState> = Out::new("state");
const POSE: Out<Pose> = Out::new("pose");
const TARGET: Out<Pose> = Out::new("target");
/// The nearest point of the nearest obstacle, with `pose` (ground truth).
const OBSTACLE: Out<Pose> = Out::new("obstacle");
/// The tag's features from the camera model, without pixels (see [`tag_view`]).
const FEATURES: Out<Features> = Out::new("features");

impl Operator for Sim {
    /// Advances flow time in a `clock: sim` flow: its steps are the flow's time.
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Master;
    const KIND: &'static str = "sim";
    const SUMMARY: &'static str =
        "simulated quadrotor: velocity commands in; camera, IMU, state and ground truth out";
    type Params = Params;
    type Config = Config;
    /// The vehicle is where a takeover ends: its commands are served at real-time priority.
    /// The one thread that computes for long, the camera's renderer, gives the priority up.
    const CONTROL_PATH: bool = true;

    fn inputs() -> Vec<PortSpec> {
        vec![COMMAND.spec(), EPISODE.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![
            IMAGE.spec(),
            IMU.spec(),
            STATE.spec(),
            POSE.spec(),
            TARGET.spec(),
            OBSTACLE.spec(),
            FEATURES.spec(),
        ]
    }

    /// Every rule of the params (`validate`), and the world file must exist and be a valid
    /// world: the one `run` flies in.
    fn configure(params: Params, base: &Path) -> Result<Config, ParamsError> {
        validate::configure(params, base)
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        run::run(node, config)
    }
}
