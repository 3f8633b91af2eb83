//! The world file (`configs/worlds/*.yaml`): arena, target tag, obstacles, spawn region and the
//! vehicle's limits. Loaded strictly: an unknown key or a bad value is an error naming the file,
//! line and field.

use std::path::{Path, PathBuf};

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;

#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error("cannot read world file {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}{at}: {message}")]
    Invalid {
        path: PathBuf,
        at: String,
        message: String,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    pub arena: Arena,
    pub target: Target,
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    pub spawn: SpawnRegion,
    pub vehicle: VehicleLimits,
}

/// The box the vehicle must stay in; leaving it counts as a collision.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arena {
    pub x_m: [f64; 2],
    pub y_m: [f64; 2],
    pub z_m: [f64; 2],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Target {
    pub family: String,
    pub id: u32,
    /// Edge of the black square, as AprilTag measures tags.
    pub size_m: f64,
    /// Centre of the tag.
    pub position_m: [f64; 3],
    /// Direction the tag faces (its outward normal), in degrees from +x towards +y.
    pub facing_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

/// Where episodes start: a rectangle cut into square cells that alternate between the training
/// and the evaluation set, so the two never share a start region (thesis §5.2.3).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpawnRegion {
    pub x_m: [f64; 2],
    pub y_m: [f64; 2],
    pub z_m: f64,
    pub cell_m: f64,
    /// Start yaw: facing the tag, give or take this much.
    pub yaw_jitter_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleLimits {
    pub radius_m: f64,
    pub max_velocity_m_s: [f64; 3],
    pub max_yaw_rate_deg_s: f64,
    pub response_time_s: f64,
}

impl World {
    /// The point of any obstacle nearest to `position` (ground truth for the scripted human),
    /// `None` in a world without obstacles.
    pub fn nearest_obstacle_point(&self, position: &Vector3<f64>) -> Option<Vector3<f64>> {
        self.obstacles
            .iter()
            .map(|o| Vector3::from_fn(|k, _| position[k].clamp(o.min_m[k], o.max_m[k])))
            .min_by(|a, b| (a - position).norm().total_cmp(&(b - position).norm()))
    }

    /// Reads and checks a world file.
    pub fn load(path: &Path) -> Result<World, WorldError> {
        let text = std::fs::read_to_string(path).map_err(|source| WorldError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(path, &text)
    }

    /// Parses world YAML; `path` only names the file in errors.
    pub fn parse(path: &Path, text: &str) -> Result<World, WorldError> {
        let world: World = marked_yaml::from_yaml(0, text).map_err(|e| {
            let (at, message) = describe(&e);
            WorldError::Invalid {
                path: path.to_path_buf(),
                at,
                message,
            }
        })?;
        world.check().map_err(|message| WorldError::Invalid {
            path: path.to_path_buf(),
            at: String::new(),
            message,
        })?;
        Ok(world)
    }

    fn check(&self) -> Result<(), String> {
        let a = &self.arena;
        for (name, [lo, hi]) in [("x_m", a.x_m), ("y_m", a.y_m), ("z_m", a.z_m)] {
            if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
                return Err(format!(
                    "arena.{name}: [{lo}, {hi}] is empty; write [min, max]"
                ));
            }
        }
        if self.target.family != "tag36h11" {
            return Err(format!(
                "target.family: '{}' cannot be rendered; the sim renders tag36h11",
                self.target.family
            ));
        }
        if self.target.id >= 587 {
            return Err(format!(
                "target.id: {} is not a tag36h11 id (0..=586)",
                self.target.id
            ));
        }
        positive("target.size_m", self.target.size_m)?;
        let s = &self.spawn;
        positive("spawn.cell_m", s.cell_m)?;
        if !(s.x_m[0] < s.x_m[1] && s.y_m[0] < s.y_m[1]) {
            return Err("spawn.x_m / spawn.y_m: each must be [min, max] with min < max".into());
        }
        let v = &self.vehicle;
        positive("vehicle.radius_m", v.radius_m)?;
        positive("vehicle.response_time_s", v.response_time_s)?;
        positive("vehicle.max_yaw_rate_deg_s", v.max_yaw_rate_deg_s)?;
        for (i, m) in v.max_velocity_m_s.iter().enumerate() {
            positive(&format!("vehicle.max_velocity_m_s[{i}]"), *m)?;
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            if (0..3).any(|k| o.min_m[k] >= o.max_m[k]) {
                return Err(format!(
                    "obstacles[{i}]: min_m must be below max_m on every axis"
                ));
            }
        }
        Ok(())
    }

    /// The tag's outward normal (horizontal, unit).
    pub fn tag_normal(&self) -> Vector3<f64> {
        let yaw = self.target.facing_deg.to_radians();
        Vector3::new(yaw.cos(), yaw.sin(), 0.0)
    }

    pub fn tag_center(&self) -> Vector3<f64> {
        Vector3::from(self.target.position_m)
    }

    /// The tag's right-hand direction as seen by someone facing it.
    pub fn tag_right(&self) -> Vector3<f64> {
        Vector3::z().cross(&self.tag_normal())
    }

    /// The four outer corners of the black square in world coordinates, in the order the
    /// AprilTag detector reports them for an upright tag: bottom-left, bottom-right, top-right,
    /// top-left (as seen from the front).
    pub fn tag_corners(&self) -> [Vector3<f64>; 4] {
        let (c, r, u) = (self.tag_center(), self.tag_right(), Vector3::z());
        let h = self.target.size_m / 2.0;
        [
            c - r * h - u * h,
            c + r * h - u * h,
            c + r * h + u * h,
            c - r * h + u * h,
        ]
    }

    /// Horizontal bearing from `position` to the tag centre (radians from +x).
    pub fn bearing_to_tag(&self, position: Vector2<f64>) -> f64 {
        let d = self.tag_center().xy() - position;
        d.y.atan2(d.x)
    }
}

fn positive(field: &str, value: f64) -> Result<(), String> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(format!("{field}: must be a positive number, got {value}"))
    }
}

fn describe(error: &marked_yaml::FromYamlError) -> (String, String) {
    match error {
        marked_yaml::FromYamlError::ParseYaml(e) => (String::new(), e.to_string()),
        marked_yaml::FromYamlError::FromNode(e) => {
            let at = e
                .start_mark()
                .map(|m| format!(":{}:{}", m.line(), m.column()))
                .unwrap_or_default();
            (at, e.to_string())
        }
    }
}

/// The world the repository ships (`configs/worlds/goto-tag.yaml`), for unit tests.
#[cfg(test)]
pub(crate) const SHIPPED: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/worlds/goto-tag.yaml"
);

#[cfg(test)]
pub(crate) fn shipped_world() -> World {
    World::load(Path::new(SHIPPED)).unwrap_or_else(|e| panic!("{e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> String {
        std::fs::read_to_string(SHIPPED).unwrap()
    }

    #[test]
    fn the_shipped_world_loads() {
        let world = World::parse(Path::new("goto-tag.yaml"), &shipped()).unwrap();
        assert_eq!(world.target.id, 0);
        let corners = world.tag_corners();
        // Facing -x: seen from the room, "right" is -y.
        assert!(corners[1].y < corners[0].y);
        assert!(corners[2].z > corners[1].z);
    }

    #[test]
    fn an_unknown_key_names_its_line() {
        let text = shipped().replace("  size_m: 0.5", "  size_m: 0.5\n  colour: red");
        let error = World::parse(Path::new("w.yaml"), &text)
            .unwrap_err()
            .to_string();
        assert!(error.contains("w.yaml:"), "{error}");
        assert!(error.contains("colour"), "{error}");
    }

    #[test]
    fn an_empty_arena_is_refused() {
        let text = shipped().replace("x_m: [-1.0, 6.0]", "x_m: [6.0, -1.0]");
        let error = World::parse(Path::new("w.yaml"), &text)
            .unwrap_err()
            .to_string();
        assert!(error.contains("arena.x_m"), "{error}");
    }

    #[test]
    fn the_nearest_obstacle_point_is_on_the_nearest_box() {
        let world = World::parse(Path::new("goto-tag.yaml"), &shipped()).unwrap();
        // The shipped boxes span x 3.2..3.8, y 2.2..3.0 and y -3.0..-2.2.
        let p = world
            .nearest_obstacle_point(&Vector3::new(3.5, 1.0, 1.2))
            .unwrap();
        assert!((p - Vector3::new(3.5, 2.2, 1.2)).norm() < 1e-9, "{p}");
        let inside = Vector3::new(3.5, -2.5, 1.0);
        assert_eq!(world.nearest_obstacle_point(&inside), Some(inside));
        let empty = World {
            obstacles: vec![],
            ..world
        };
        assert_eq!(empty.nearest_obstacle_point(&inside), None);
    }
}
