//! Renders what the camera sees: the tag on its wall, the floor, the ceiling and the obstacles,
//! by casting one ray per pixel (16 per pixel where the tag is, so its edges are exact to a
//! fraction of a pixel), then lighting, blur and sensor noise.

use nalgebra::Vector3;
use rand::Rng;
use schemars::JsonSchema;
use serde::Deserialize;

use crate::{camera::Camera, tag_pattern::TagPattern, world::World};

/// Image degradations (`params.image`).
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct ImageParams {
    /// Gaussian blur, standard deviation in pixels (0 = sharp).
    pub blur_px: f64,
    /// Sensor noise, standard deviation in grey levels (0..255).
    pub noise: f64,
    /// Episode-to-episode brightness: each episode's light level is drawn from 1 ± this.
    pub light_variation: f64,
}

impl Default for ImageParams {
    fn default() -> Self {
        ImageParams {
            blur_px: 0.7,
            noise: 3.0,
            light_variation: 0.25,
        }
    }
}

/// How the scene is lit for one episode (drawn at reset): overall level and a left-to-right
/// gradient across the wall, like a window on one side.
#[derive(Debug, Clone, Copy)]
pub struct Lighting {
    pub level: f64,
    pub gradient: f64,
}

impl Lighting {
    pub const NEUTRAL: Lighting = Lighting {
        level: 1.0,
        gradient: 0.0,
    };

    pub fn random(variation: f64, rng: &mut impl Rng) -> Lighting {
        if variation <= 0.0 {
            return Lighting::NEUTRAL;
        }
        Lighting {
            level: 1.0 + rng.random_range(-variation..=variation),
            gradient: rng.random_range(-variation..=variation) * 0.5,
        }
    }
}

const WALL: f64 = 0.55;
const CEILING: f64 = 0.8;
const OBSTACLE: f64 = 0.3;
const FLOOR_TILES: [f64; 2] = [0.35, 0.45];
const TAG_BLACK: f64 = 0.06;
const TAG_WHITE: f64 = 0.95;
/// Samples per pixel side where the tag is (4×4 = 16 samples).
const SUPERSAMPLE: usize = 4;

/// The world's geometry, prepared once for rendering many frames.
#[derive(Debug, Clone)]
pub struct Scene {
    pattern: TagPattern,
    tag_center: Vector3<f64>,
    tag_normal: Vector3<f64>,
    tag_right: Vector3<f64>,
    cell_m: f64,
    ceiling_z: f64,
    obstacles: Vec<(Vector3<f64>, Vector3<f64>)>,
    /// Outer corners of the white border, for the supersampled region.
    tag_outline: [Vector3<f64>; 4],
}

impl Scene {
    pub fn new(world: &World) -> Scene {
        let pattern = TagPattern::tag36h11(world.target.id);
        // The black square is `cells - 2` cells wide.
        let cell_m = world.target.size_m / (pattern.cells as f64 - 2.0);
        let (c, r, u) = (world.tag_center(), world.tag_right(), Vector3::z());
        let h = cell_m * pattern.cells as f64 / 2.0;
        Scene {
            tag_center: c,
            tag_normal: world.tag_normal(),
            tag_right: r,
            cell_m,
            ceiling_z: world.arena.z_m[1],
            obstacles: world
                .obstacles
                .iter()
                .map(|o| (Vector3::from(o.min_m), Vector3::from(o.max_m)))
                .collect(),
            tag_outline: [
                c - r * h - u * h,
                c + r * h - u * h,
                c + r * h + u * h,
                c - r * h + u * h,
            ],
            pattern,
        }
    }

    /// Renders a mono8 frame into `out` (resized to width×height).
    pub fn render(
        &self,
        camera: &Camera,
        lighting: Lighting,
        params: &ImageParams,
        rng: &mut impl Rng,
        out: &mut Vec<u8>,
    ) {
        let (w, h) = (camera.width as usize, camera.height as usize);
        let mut radiance = vec![0f32; w * h];
        let fine = self.tag_region(camera);
        let origin = *camera.position();
        let step = 1.0 / SUPERSAMPLE as f64;
        for y in 0..h {
            for x in 0..w {
                let inside =
                    fine.is_some_and(|(x0, y0, x1, y1)| x >= x0 && x <= x1 && y >= y0 && y <= y1);
                let value = if inside {
                    let mut sum = 0.0;
                    for sy in 0..SUPERSAMPLE {
                        for sx in 0..SUPERSAMPLE {
                            let u = x as f64 + (sx as f64 + 0.5) * step;
                            let v = y as f64 + (sy as f64 + 0.5) * step;
                            sum += self.shade(&origin, &camera.ray(u, v));
                        }
                    }
                    sum / (SUPERSAMPLE * SUPERSAMPLE) as f64
                } else {
                    self.shade(&origin, &camera.ray(x as f64 + 0.5, y as f64 + 0.5))
                };
                let across = x as f64 / w as f64 - 0.5;
                let light = lighting.level * (1.0 + lighting.gradient * across);
                radiance[y * w + x] = (value * light * 255.0) as f32;
            }
        }
        if params.blur_px > 0.0 {
            gaussian_blur(&mut radiance, w, h, params.blur_px);
        }
        out.clear();
        out.reserve(w * h);
        let noise = params.noise as f32;
        out.extend(radiance.iter().map(|&r| {
            let n = if noise > 0.0 {
                noise * standard_normal(rng)
            } else {
                0.0
            };
            (r + n).round().clamp(0.0, 255.0) as u8
        }));
    }

    /// Brightness (0..1) of what the ray from `origin` along `ray` hits first.
    fn shade(&self, origin: &Vector3<f64>, ray: &Vector3<f64>) -> f64 {
        let mut nearest = f64::INFINITY;
        let mut value = CEILING;
        // The wall the tag hangs on.
        let facing = ray.dot(&self.tag_normal);
        if facing < -1e-12 {
            let t = (self.tag_center - origin).dot(&self.tag_normal) / facing;
            if t > 0.0 {
                nearest = t;
                let hit = origin + ray * t - self.tag_center;
                value = self.wall_at(hit.dot(&self.tag_right), hit.z);
            }
        }
        if ray.z < -1e-12 {
            let t = -origin.z / ray.z;
            if t > 0.0 && t < nearest {
                nearest = t;
                let hit = origin + ray * t;
                let tile = (hit.x.floor() as i64 + hit.y.floor() as i64).rem_euclid(2) as usize;
                value = FLOOR_TILES[tile];
            }
        } else if ray.z > 1e-12 {
            let t = (self.ceiling_z - origin.z) / ray.z;
            if t > 0.0 && t < nearest {
                nearest = t;
                value = CEILING;
            }
        }
        for (lo, hi) in &self.obstacles {
            if let Some(t) = slab_hit(origin, ray, lo, hi) {
                if t < nearest {
                    nearest = t;
                    value = OBSTACLE;
                }
            }
        }
        value
    }

    /// The wall at (`right`, `up`) metres from the tag centre: the tag's cells, or bare wall.
    fn wall_at(&self, right: f64, up: f64) -> f64 {
        let half = self.cell_m * self.pattern.cells as f64 / 2.0;
        let col = ((right + half) / self.cell_m).floor();
        let row = ((half - up) / self.cell_m).floor();
        let n = self.pattern.cells as f64;
        if col < 0.0 || row < 0.0 || col >= n || row >= n {
            return WALL;
        }
        if self.pattern.is_white(col as usize, row as usize) {
            TAG_WHITE
        } else {
            TAG_BLACK
        }
    }

    /// The pixel box (inclusive) the tag with its white border covers, with a margin; `None`
    /// when any corner is behind the camera (then the whole tag is not in front, or barely).
    fn tag_region(&self, camera: &Camera) -> Option<(usize, usize, usize, usize)> {
        let corners: Option<Vec<_>> = self.tag_outline.iter().map(|c| camera.project(c)).collect();
        let corners = corners?;
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for c in &corners {
            x0 = x0.min(c.x);
            y0 = y0.min(c.y);
            x1 = x1.max(c.x);
            y1 = y1.max(c.y);
        }
        let (w, h) = (f64::from(camera.width), f64::from(camera.height));
        if x1 < 0.0 || y1 < 0.0 || x0 >= w || y0 >= h {
            return None;
        }
        let clamp = |v: f64, max: f64| (v.clamp(0.0, max - 1.0)) as usize;
        Some((
            clamp(x0 - 2.0, w),
            clamp(y0 - 2.0, h),
            clamp(x1 + 2.0, w),
            clamp(y1 + 2.0, h),
        ))
    }
}

/// Distance along `ray` to an axis-aligned box, if the ray enters it ahead of `origin`.
fn slab_hit(
    origin: &Vector3<f64>,
    ray: &Vector3<f64>,
    lo: &Vector3<f64>,
    hi: &Vector3<f64>,
) -> Option<f64> {
    let (mut near, mut far) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        if ray[k].abs() < 1e-12 {
            if origin[k] < lo[k] || origin[k] > hi[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((lo[k] - origin[k]) / ray[k], (hi[k] - origin[k]) / ray[k]);
        near = near.max(a.min(b));
        far = far.min(a.max(b));
        if near > far {
            return None;
        }
    }
    (near > 0.0).then_some(near)
}

/// Separable Gaussian blur in place.
fn gaussian_blur(image: &mut [f32], w: usize, h: usize, sigma: f64) {
    let radius = (sigma * 2.5).ceil() as usize;
    let kernel: Vec<f32> = (0..=2 * radius)
        .map(|i| {
            let d = i as f64 - radius as f64;
            (-d * d / (2.0 * sigma * sigma)).exp() as f32
        })
        .collect();
    let total: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / total).collect();
    let mut scratch = vec![0f32; image.len()];
    let tap = |i: usize, d: usize, len: usize| (i + d).saturating_sub(radius).min(len - 1);
    for y in 0..h {
        let row = &image[y * w..(y + 1) * w];
        for x in 0..w {
            scratch[y * w + x] = kernel
                .iter()
                .enumerate()
                .map(|(d, k)| k * row[tap(x, d, w)])
                .sum();
        }
    }
    for y in 0..h {
        for x in 0..w {
            image[y * w + x] = kernel
                .iter()
                .enumerate()
                .map(|(d, k)| k * scratch[tap(y, d, h) * w + x])
                .sum();
        }
    }
}

/// A standard normal sample from two uniforms (Box–Muller, one of the pair).
#[inline]
fn standard_normal(rng: &mut impl Rng) -> f32 {
    let u1: f32 = rng.random::<f32>().max(1e-7);
    let u2: f32 = rng.random::<f32>();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}
