//! The world file (`configs/worlds/*.yaml`): arena, target tag, obstacles, spawn region and the
//! vehicle's limits. Loaded strictly: an unknown key or a bad value is an error naming the file,
//! line and field.

use std::path::Path;

use nalgebra::{Vector2, Vector3};
use serde::Deserialize;

use crate::SimError;

/// At most this many spawn cells: `spawn::cells` lists them all, so a tiny `cell_m` over a large
/// rectangle must not ask for billions.
const MAX_SPAWN_CELLS: f64 = 1_000_000.0;
/// Gusts: at most this many onsets per second, this fast (m/s), this long (s).
const MAX_GUST_RATE_HZ: f64 = 10.0;
const MAX_GUST_M_S: f64 = 10.0;
const MAX_GUST_S: f64 = 60.0;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    pub arena: Arena,
    pub target: Target,
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    pub spawn: SpawnRegion,
    pub vehicle: VehicleLimits,
    /// Wind gusts; absent, the air is still (and nothing random is drawn for it).
    #[serde(default)]
    pub gusts: Option<Gusts>,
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
    /// Turned further away from the tag by an angle drawn from `[min, max]` degrees, to the
    /// left or the right at random (on top of the jitter), so the tag can start out of view.
    /// Absent: no offset.
    #[serde(default)]
    pub yaw_offset_deg: Option<[f64; 2]>,
    /// Keep only starts from which the camera sees the tag (every corner 4 px inside the
    /// frame, no part behind an obstacle): a start is drawn again from the same seeded stream
    /// until it shows the tag. Default false.
    #[serde(default)]
    pub tag_in_view: bool,
}

/// Gusts (`gusts:`, see `gusts.rs`): a seeded random wind pushing the vehicle over the ground.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gusts {
    /// Gust onsets per second, on average (a Poisson process).
    pub rate_hz: f64,
    /// Each gust's peak speed (m/s over the ground), drawn uniformly from `[min, max]`.
    pub peak_m_s: [f64; 2],
    /// Each gust's duration (s), drawn uniformly from `[min, max]`.
    pub duration_s: [f64; 2],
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
    pub fn load(path: &Path) -> Result<World, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::ReadWorld {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(path, &text)
    }

    /// Parses world YAML; `path` only names the file in errors.
    pub fn parse(path: &Path, text: &str) -> Result<World, SimError> {
        let world: World =
            marked_yaml::from_yaml(0, text).map_err(|source| SimError::ParseWorld {
                path: path.to_path_buf(),
                at: position(&source),
                source: Box::new(source),
            })?;
        world.check().map_err(|e| SimError::InvalidWorld {
            path: path.to_path_buf(),
            field: e.field,
            message: e.message,
        })?;
        Ok(world)
    }

    /// Every value finite and every range non-empty, so no later arithmetic (a clamp, a grid of
    /// spawn cells) can panic or run away. The error is the field's dotted path and why.
    fn check(&self) -> Result<(), Invalid> {
        let a = &self.arena;
        for (name, [lo, hi]) in [("x_m", a.x_m), ("y_m", a.y_m), ("z_m", a.z_m)] {
            finite(&format!("arena.{name}"), &[lo, hi])?;
            if lo >= hi {
                return Err(Invalid::new(
                    format!("arena.{name}"),
                    format!("[{lo}, {hi}] is empty; write [min, max]"),
                ));
            }
        }
        let t = &self.target;
        if t.family != "tag36h11" {
            return Err(Invalid::new(
                "target.family",
                format!(
                    "'{}' cannot be rendered; the sim renders tag36h11",
                    t.family
                ),
            ));
        }
        if t.id >= 587 {
            return Err(Invalid::new(
                "target.id",
                format!("{} is not a tag36h11 id (0..=586)", t.id),
            ));
        }
        positive("target.size_m", t.size_m)?;
        finite("target.position_m", &t.position_m)?;
        finite("target.facing_deg", &[t.facing_deg])?;
        self.check_spawn()?;
        let v = &self.vehicle;
        positive("vehicle.radius_m", v.radius_m)?;
        positive("vehicle.response_time_s", v.response_time_s)?;
        positive("vehicle.max_yaw_rate_deg_s", v.max_yaw_rate_deg_s)?;
        for (i, m) in v.max_velocity_m_s.iter().enumerate() {
            positive(&format!("vehicle.max_velocity_m_s[{i}]"), *m)?;
        }
        if let Some(gusts) = &self.gusts {
            check_gusts(gusts)?;
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            finite(&format!("obstacles[{i}].min_m"), &o.min_m)?;
            finite(&format!("obstacles[{i}].max_m"), &o.max_m)?;
            if (0..3).any(|k| o.min_m[k] >= o.max_m[k]) {
                return Err(Invalid::new(
                    format!("obstacles[{i}]"),
                    "min_m must be below max_m on every axis",
                ));
            }
        }
        Ok(())
    }

    /// The spawn rectangle holds whole cells of both sets (a set without a cell would start its
    /// episodes in the other set's), and not more than [`MAX_SPAWN_CELLS`].
    fn check_spawn(&self) -> Result<(), Invalid> {
        let s = &self.spawn;
        finite("spawn.x_m", &s.x_m)?;
        finite("spawn.y_m", &s.y_m)?;
        finite("spawn.z_m", &[s.z_m])?;
        positive("spawn.cell_m", s.cell_m)?;
        if !(s.yaw_jitter_deg.is_finite() && (0.0..=180.0).contains(&s.yaw_jitter_deg)) {
            return Err(Invalid::new(
                "spawn.yaw_jitter_deg",
                format!("must be degrees in [0, 180], got {}", s.yaw_jitter_deg),
            ));
        }
        if let Some(offset) = s.yaw_offset_deg {
            range("spawn.yaw_offset_deg", offset, 0.0, 180.0, "degrees")?;
        }
        if !(s.x_m[0] < s.x_m[1] && s.y_m[0] < s.y_m[1]) {
            return Err(Invalid::new(
                "spawn.x_m / spawn.y_m",
                "each must be [min, max] with min < max",
            ));
        }
        let nx = ((s.x_m[1] - s.x_m[0]) / s.cell_m).floor();
        let ny = ((s.y_m[1] - s.y_m[0]) / s.cell_m).floor();
        if !(nx >= 1.0 && ny >= 1.0 && nx * ny >= 2.0) {
            return Err(Invalid::new(
                "spawn.cell_m",
                format!(
                    "{} m cells do not fit twice in the spawn rectangle: the training and the \
                     evaluation set need a cell each",
                    s.cell_m
                ),
            ));
        }
        if nx * ny > MAX_SPAWN_CELLS {
            return Err(Invalid::new(
                "spawn.cell_m",
                format!(
                    "{} m cells cut the spawn rectangle into {} cells, more than {MAX_SPAWN_CELLS}",
                    s.cell_m,
                    nx * ny
                ),
            ));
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

/// Gusts the sim can blow: a few per second at most, no faster than a strong breeze, each
/// lasting a moment to a minute.
fn check_gusts(g: &Gusts) -> Result<(), Invalid> {
    if !(0.0..=MAX_GUST_RATE_HZ).contains(&g.rate_hz) {
        return Err(Invalid::new(
            "gusts.rate_hz",
            format!(
                "must be onsets per second in [0, {MAX_GUST_RATE_HZ}], got {}",
                g.rate_hz
            ),
        ));
    }
    range("gusts.peak_m_s", g.peak_m_s, 0.0, MAX_GUST_M_S, "m/s")?;
    range("gusts.duration_s", g.duration_s, 0.0, MAX_GUST_S, "seconds")?;
    if g.duration_s[0] <= 0.0 {
        return Err(Invalid::new(
            "gusts.duration_s",
            format!("a gust must last some time, got {}", g.duration_s[0]),
        ));
    }
    Ok(())
}

/// `[min, max]` with `lo <= min <= max <= hi`.
fn range(field: &str, [min, max]: [f64; 2], lo: f64, hi: f64, unit: &str) -> Result<(), Invalid> {
    // Written so that NaN fails too.
    if !((lo..=hi).contains(&min) && (lo..=hi).contains(&max)) {
        return Err(Invalid::new(
            field,
            format!("must be {unit} in [{lo}, {hi}], got [{min}, {max}]"),
        ));
    }
    if min > max {
        return Err(Invalid::new(
            field,
            format!("[{min}, {max}] is empty; write [min, max]"),
        ));
    }
    Ok(())
}

/// A world value the sim cannot fly in: its dotted path and why.
struct Invalid {
    field: String,
    message: String,
}

impl Invalid {
    fn new(field: impl Into<String>, message: impl Into<String>) -> Invalid {
        Invalid {
            field: field.into(),
            message: message.into(),
        }
    }
}

fn positive(field: &str, value: f64) -> Result<(), Invalid> {
    if value > 0.0 && value.is_finite() {
        Ok(())
    } else {
        Err(Invalid::new(
            field,
            format!("must be a positive number, got {value}"),
        ))
    }
}

fn finite(field: &str, values: &[f64]) -> Result<(), Invalid> {
    match values.iter().find(|v| !v.is_finite()) {
        None => Ok(()),
        Some(v) => Err(Invalid::new(field, format!("must be finite, got {v}"))),
    }
}

/// `:line:column` of a shape error, or nothing when the parser cannot tell.
fn position(error: &marked_yaml::FromYamlError) -> String {
    match error {
        marked_yaml::FromYamlError::ParseYaml(_) => String::new(),
        marked_yaml::FromYamlError::FromNode(e) => e
            .start_mark()
            .map(|m| format!(":{}:{}", m.line(), m.column()))
            .unwrap_or_default(),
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

/// The hard world (`configs/worlds/goto-tag-hard.yaml`), for unit tests.
#[cfg(test)]
pub(crate) const HARD: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/worlds/goto-tag-hard.yaml"
);

#[cfg(test)]
pub(crate) fn hard_world() -> World {
    World::load(Path::new(HARD)).unwrap_or_else(|e| panic!("{e}"))
}

/// The pillar world (`configs/worlds/goto-tag-pillar.yaml`), for unit tests.
#[cfg(test)]
pub(crate) fn pillar_world() -> World {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/worlds/goto-tag-pillar.yaml"
    );
    World::load(Path::new(path)).unwrap_or_else(|e| panic!("{e}"))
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
    fn values_that_would_panic_later_are_refused_with_their_field() {
        for (from, to, field) in [
            ("[3.2, 2.2, 0.0]", "[.nan, 2.2, 0.0]", "obstacles[0].min_m"),
            (
                "position_m: [6.0, 0.0, 1.2]",
                "position_m: [.inf, 0.0, 1.2]",
                "target.position_m",
            ),
            ("x_m: [0.5, 3.0]", "x_m: [0.5, .inf]", "spawn.x_m"),
            ("cell_m: 0.5", "cell_m: 0.000001", "spawn.cell_m"),
            ("cell_m: 0.5", "cell_m: 2.5", "spawn.cell_m"),
            (
                "yaw_jitter_deg: 15",
                "yaw_jitter_deg: .nan",
                "spawn.yaw_jitter_deg",
            ),
        ] {
            assert!(shipped().contains(from), "{from}");
            let text = shipped().replacen(from, to, 1);
            let error = World::parse(Path::new("w.yaml"), &text)
                .unwrap_err()
                .to_string();
            assert!(error.contains(field), "{to}: {error}");
        }
    }

    #[test]
    fn the_easy_world_has_no_gusts_or_offset_and_the_hard_one_both() {
        let easy = World::parse(Path::new("goto-tag.yaml"), &shipped()).unwrap();
        assert!(easy.gusts.is_none() && easy.spawn.yaw_offset_deg.is_none());
        let hard = hard_world();
        assert!(hard.gusts.is_some_and(|g| g.rate_hz > 0.0));
        assert!(hard.spawn.yaw_offset_deg.is_some());
    }

    #[test]
    fn bad_gusts_and_offsets_are_refused_with_their_field() {
        let hard = std::fs::read_to_string(HARD).unwrap();
        for (from, to, field) in [
            ("rate_hz: 0.6", "rate_hz: -1", "gusts.rate_hz"),
            ("rate_hz: 0.6", "rate_hz: .nan", "gusts.rate_hz"),
            ("rate_hz: 0.6", "rate_hz: 1000", "gusts.rate_hz"),
            (
                "peak_m_s: [0.6, 1.3]",
                "peak_m_s: [0.7, 0.3]",
                "gusts.peak_m_s",
            ),
            (
                "peak_m_s: [0.6, 1.3]",
                "peak_m_s: [0.3, .inf]",
                "gusts.peak_m_s",
            ),
            (
                "peak_m_s: [0.6, 1.3]",
                "peak_m_s: [-0.3, 0.7]",
                "gusts.peak_m_s",
            ),
            (
                "duration_s: [1.0, 2.5]",
                "duration_s: [0, 2.0]",
                "gusts.duration_s",
            ),
            (
                "duration_s: [1.0, 2.5]",
                "duration_s: [1.0, 1e9]",
                "gusts.duration_s",
            ),
            (
                "yaw_offset_deg: [20, 31]",
                "yaw_offset_deg: [40, 15]",
                "spawn.yaw_offset_deg",
            ),
            (
                "yaw_offset_deg: [20, 31]",
                "yaw_offset_deg: [15, 200]",
                "spawn.yaw_offset_deg",
            ),
            (
                "yaw_offset_deg: [20, 31]",
                "yaw_offset_deg: [.nan, 40]",
                "spawn.yaw_offset_deg",
            ),
        ] {
            assert!(hard.contains(from), "{from}");
            let text = hard.replacen(from, to, 1);
            let error = World::parse(Path::new("w.yaml"), &text)
                .unwrap_err()
                .to_string();
            assert!(error.contains(field), "{to}: {error}");
        }
    }

    #[test]
    fn an_unknown_gust_key_or_a_missing_one_names_it() {
        let hard = std::fs::read_to_string(HARD).unwrap();
        for (text, word) in [
            (
                hard.replacen("rate_hz: 0.6", "rate_hz: 0.6\n  gustiness: 2", 1),
                "gustiness",
            ),
            (hard.replacen("  rate_hz: 0.6", "", 1), "rate_hz"),
        ] {
            let error = World::parse(Path::new("w.yaml"), &text)
                .unwrap_err()
                .to_string();
            assert!(error.contains("w.yaml") && error.contains(word), "{error}");
        }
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
