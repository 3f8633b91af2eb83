//! The message catalogue (DESIGN §5). One file per topic area.

mod control;
mod example;
mod gaze;
mod human;
mod perception;
mod policy;
mod sensors;
mod task;
mod vehicle;

pub use control::{ControlTick, InterventionCause};
pub use example::Tick;
pub use gaze::{FilteredGaze, GazeLabel};
pub use human::HumanInput;
pub use perception::{Features, TagDetection, TagDetections};
pub use policy::{ModelFile, PolicyAction, PolicyInfo};
pub use sensors::{Gaze, Image, ImageEncoding, Imu, Pose};
pub use task::{EpisodeEvent, EpisodeEventKind, EpisodeKind, TaskOutcome, TaskStatus};
pub use vehicle::{ControlSource, FlightMode, VehicleCommand, VehicleState, Velocity};
