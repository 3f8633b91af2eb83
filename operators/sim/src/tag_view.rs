//! The tag as the camera model sees it, without pixels: its corners projected through the sim's
//! pinhole camera, kept only where the AprilTag detector would find it (all four corners inside
//! the frame by a margin, no part of the tag behind an obstacle), with the detector's corner
//! noise and its misses. The sim publishes them as `features`, in the AprilTag operator's
//! layout ([`Features::of_tag`]), at every camera frame: experiments that need no pixels run
//! without rendering or detecting, and metrics can judge what the camera could have shown.
//! `tests/detect_rendered.rs` holds the rule and the noise against the real detector on
//! rendered frames.

use hitl_pinhole::Camera;
use hitl_schemas::{Features, Header};
use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use schemars::JsonSchema;
use serde::Deserialize;

use crate::{render::slab_hit, World};

/// What the detector finds, as a model (`features` in the sim's params).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TagViewParams {
    /// Every corner at least this far inside the frame (pixels); nearer the edge the detector
    /// loses the tag's white border.
    #[serde(default = "default_margin_px")]
    pub margin_px: f64,
    /// Standard deviation of each corner coordinate's error (pixels). The default is the
    /// detector's own on the builtin engine's frames (median corner error 0.12 px,
    /// `tests/tag_view.rs`).
    #[serde(default = "default_noise_px")]
    pub noise_px: f64,
    /// Share of frames with the tag in view in which it is not reported (0..1).
    #[serde(default)]
    pub dropout: f64,
}

impl Default for TagViewParams {
    fn default() -> Self {
        TagViewParams {
            margin_px: default_margin_px(),
            noise_px: default_noise_px(),
            dropout: 0.0,
        }
    }
}

fn default_margin_px() -> f64 {
    4.0
}
fn default_noise_px() -> f64 {
    0.11
}

/// Points across the tag's black square per side checked for occlusion: a pillar narrower than
/// the tag hides its middle and leaves the corners in view, and the detector then fails.
const OCCLUSION_GRID: usize = 5;

/// The tag and what may hide it, prepared once.
#[derive(Debug, Clone)]
pub struct TagView {
    params: TagViewParams,
    corners: [Vector3<f64>; 4],
    /// Points of the tag's black square, the corners among them.
    points: Vec<Vector3<f64>>,
    center: Vector3<f64>,
    normal: Vector3<f64>,
    obstacles: Vec<(Vector3<f64>, Vector3<f64>)>,
}

impl TagView {
    pub fn new(world: &World, params: TagViewParams) -> TagView {
        let corners = world.tag_corners();
        let (center, right) = (world.tag_center(), world.tag_right());
        let up = Vector3::z();
        let half = world.target.size_m / 2.0;
        let last = (OCCLUSION_GRID - 1) as f64;
        let points = (0..OCCLUSION_GRID)
            .flat_map(|i| (0..OCCLUSION_GRID).map(move |j| (i as f64 / last, j as f64 / last)))
            .map(|(a, b)| center + right * (2.0 * a - 1.0) * half + up * (2.0 * b - 1.0) * half)
            .collect();
        TagView {
            params,
            corners,
            points,
            center,
            normal: world.tag_normal(),
            obstacles: world
                .obstacles
                .iter()
                .map(|o| (Vector3::from(o.min_m), Vector3::from(o.max_m)))
                .collect(),
        }
    }

    /// The tag's corners in pixels where the rule says the detector sees it: in front of the
    /// camera and facing it, every corner `margin_px` inside the frame, no part of it hidden.
    pub fn visible_corners(&self, camera: &Camera) -> Option<[[f64; 2]; 4]> {
        let origin = *camera.position();
        if (origin - self.center).dot(&self.normal) <= 0.0 {
            return None;
        }
        let margin = self.params.margin_px;
        let (w, h) = (f64::from(camera.width), f64::from(camera.height));
        let mut pixels = [[0.0; 2]; 4];
        for (pixel, corner) in pixels.iter_mut().zip(&self.corners) {
            let p = camera.project(corner)?;
            let inside = p.x >= margin && p.x <= w - margin && p.y >= margin && p.y <= h - margin;
            if !inside {
                return None;
            }
            *pixel = [p.x, p.y];
        }
        let hidden = self.points.iter().any(|point| self.blocked(&origin, point));
        (!hidden).then_some(pixels)
    }

    /// What the detector would report: the visible corners with its noise, or nothing on a
    /// dropout.
    pub fn observe(&self, camera: &Camera, rng: &mut ChaCha8Rng) -> Option<[[f64; 2]; 4]> {
        let mut corners = self.visible_corners(camera)?;
        if self.params.dropout > 0.0 && rng.random::<f64>() < self.params.dropout {
            return None;
        }
        for corner in corners.iter_mut().flatten() {
            *corner += self.params.noise_px * crate::render::standard_normal(rng) as f64;
        }
        Some(corners)
    }

    /// The features of one frame, stamped with its instant.
    pub fn features(
        &self,
        camera: &Camera,
        rng: &mut ChaCha8Rng,
        header: Header,
        frame: u64,
    ) -> Features {
        let corners = self.observe(camera, rng);
        Features::of_tag(corners.as_ref(), camera.width, camera.height, header, frame)
    }

    /// Whether an obstacle stands between `origin` and `point`.
    fn blocked(&self, origin: &Vector3<f64>, point: &Vector3<f64>) -> bool {
        let way = point - origin;
        let inverse = Vector3::new(1.0 / way.x, 1.0 / way.y, 1.0 / way.z);
        self.obstacles
            .iter()
            .any(|(lo, hi)| slab_hit(origin, &inverse, lo, hi).is_some_and(|t| t < 1.0 - 1e-9))
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use hitl_pinhole::CameraParams;
    use rand::SeedableRng;

    use super::*;

    fn world(name: &str) -> World {
        let path = format!("{}/../../configs/worlds/{name}", env!("CARGO_MANIFEST_DIR"));
        World::load(Path::new(&path)).unwrap()
    }

    fn facing_tag(world: &World, x: f64, y: f64) -> Camera {
        let mut position = world.tag_center();
        position.x = x;
        position.y = y;
        let yaw = world.bearing_to_tag(position.xy());
        Camera::posed(&CameraParams::default(), position, yaw)
    }

    #[test]
    fn a_tag_ahead_is_seen_and_one_behind_or_turned_away_is_not() {
        let world = world("goto-tag.yaml");
        let view = TagView::new(&world, TagViewParams::default());
        let camera = facing_tag(&world, 2.0, 0.0);
        let corners = view.visible_corners(&camera).unwrap();
        // Straight ahead: the tag is centred.
        let cx = corners.iter().map(|c| c[0]).sum::<f64>() / 4.0;
        assert!(
            (cx - f64::from(camera.width) / 2.0).abs() < 1.0,
            "{corners:?}"
        );
        let turned = Camera::posed(&CameraParams::default(), *camera.position(), 1.2);
        assert_eq!(view.visible_corners(&turned), None);
        let behind = facing_tag(&world, 8.0, 0.0);
        assert_eq!(view.visible_corners(&behind), None);
    }

    #[test]
    fn the_pillar_hides_the_tag_from_behind_it_and_not_from_the_side() {
        let world = world("goto-tag-hard.yaml");
        let view = TagView::new(&world, TagViewParams::default());
        assert_eq!(view.visible_corners(&facing_tag(&world, 1.5, 0.0)), None);
        assert!(view
            .visible_corners(&facing_tag(&world, 1.5, 1.6))
            .is_some());
    }

    #[test]
    fn a_corner_nearer_the_edge_than_the_margin_is_out_of_view() {
        let world = world("goto-tag.yaml");
        let camera = facing_tag(&world, 2.0, 0.0);
        let seen = TagView::new(&world, TagViewParams::default()).visible_corners(&camera);
        let edge = seen
            .unwrap()
            .iter()
            .map(|c| c[0])
            .fold(f64::INFINITY, f64::min);
        let wide = TagViewParams {
            margin_px: edge + 1.0,
            ..TagViewParams::default()
        };
        assert_eq!(TagView::new(&world, wide).visible_corners(&camera), None);
    }

    #[test]
    fn noise_and_dropout_follow_their_params() {
        let world = world("goto-tag.yaml");
        let camera = facing_tag(&world, 2.0, 0.3);
        let exact = TagView::new(&world, TagViewParams::default())
            .visible_corners(&camera)
            .unwrap();
        let params = TagViewParams {
            noise_px: 0.5,
            dropout: 0.25,
            ..TagViewParams::default()
        };
        let view = TagView::new(&world, params);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (mut missed, mut squares, mut n) = (0, 0.0, 0.0);
        for _ in 0..4_000 {
            match view.observe(&camera, &mut rng) {
                None => missed += 1,
                Some(corners) => {
                    for (c, e) in corners.iter().flatten().zip(exact.iter().flatten()) {
                        squares += (c - e).powi(2);
                        n += 1.0;
                    }
                }
            }
        }
        let share = f64::from(missed) / 4_000.0;
        assert!((share - 0.25).abs() < 0.03, "{share}");
        let sd = (squares / n).sqrt();
        assert!((sd - 0.5).abs() < 0.02, "{sd}");
        let features = view.features(&camera, &mut rng, Header::default(), 3);
        assert_eq!(features.names, Features::tag_names());
    }
}
