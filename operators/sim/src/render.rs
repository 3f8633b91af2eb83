//! Renders what the camera sees: the tag on its wall, the floor, the ceiling and the obstacles,
//! by casting one ray per pixel (16 per pixel where the tag is, so its edges are exact to a
//! fraction of a pixel), then lighting, blur and sensor noise.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use schemars::JsonSchema;
use serde::Deserialize;

use hitl_pinhole::Camera;

use crate::{tag_pattern::TagPattern, world::World};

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
/// Samples per pixel side where an edge crosses the pixel (4×4 = 16 samples).
const SUPERSAMPLE: usize = 4;
/// Precomputed noise samples (a prime, so strided reads cycle through all of them).
const NOISE_TABLE: usize = 65_521;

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
    /// Standard normal samples for sensor noise.
    noise: Vec<f32>,
}

impl Scene {
    pub fn new(world: &World) -> Scene {
        let pattern = TagPattern::tag36h11(world.target.id);
        // The black square is `cells - 2` cells wide.
        let cell_m = world.target.size_m / (pattern.cells as f64 - 2.0);
        Scene {
            tag_center: world.tag_center(),
            tag_normal: world.tag_normal(),
            tag_right: world.tag_right(),
            cell_m,
            ceiling_z: world.arena.z_m[1],
            obstacles: world
                .obstacles
                .iter()
                .map(|o| (Vector3::from(o.min_m), Vector3::from(o.max_m)))
                .collect(),
            noise: {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x006e_6f69_7365);
                (0..NOISE_TABLE)
                    .map(|_| standard_normal(&mut rng))
                    .collect()
            },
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
        let origin = *camera.position();
        // Shade every pixel corner once (shared by four pixels). A pixel whose corners agree is
        // uniform; only pixels an edge crosses are supersampled.
        let mut corners = vec![0f64; (w + 1) * (h + 1)];
        for y in 0..=h {
            for x in 0..=w {
                corners[y * (w + 1) + x] = self.shade(&origin, &camera.ray(x as f64, y as f64));
            }
        }
        let mut radiance = vec![0f32; w * h];
        let step = 1.0 / SUPERSAMPLE as f64;
        for y in 0..h {
            for x in 0..w {
                let at = |dx: usize, dy: usize| corners[(y + dy) * (w + 1) + x + dx];
                let c = at(0, 0);
                let value = if at(1, 0) == c && at(0, 1) == c && at(1, 1) == c {
                    c
                } else {
                    let mut sum = 0.0;
                    for sy in 0..SUPERSAMPLE {
                        for sx in 0..SUPERSAMPLE {
                            let u = x as f64 + (sx as f64 + 0.5) * step;
                            let v = y as f64 + (sy as f64 + 0.5) * step;
                            sum += self.shade(&origin, &camera.ray(u, v));
                        }
                    }
                    sum / (SUPERSAMPLE * SUPERSAMPLE) as f64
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
        if noise > 0.0 {
            // Gaussian noise from the scene's table, read from a random place with a random
            // stride each frame: far cheaper than a fresh sample per pixel, and uncorrelated
            // enough for a detector.
            let n = self.noise.len();
            let (mut i, stride) = (rng.random_range(0..n), rng.random_range(1..n));
            out.extend(radiance.iter().map(|&r| {
                i = (i + stride) % n;
                (r + noise * self.noise[i]).round().clamp(0.0, 255.0) as u8
            }));
        } else {
            out.extend(radiance.iter().map(|&r| r.round().clamp(0.0, 255.0) as u8));
        }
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
                let (x, y) = (origin.x + ray.x * t, origin.y + ray.y * t);
                // Offset so truncation is floor for any floor inside ±1 km.
                let tile = ((x + 1024.0) as i64 + (y + 1024.0) as i64) & 1;
                value = FLOOR_TILES[tile as usize];
            }
        } else if ray.z > 1e-12 {
            let t = (self.ceiling_z - origin.z) / ray.z;
            if t > 0.0 && t < nearest {
                nearest = t;
                value = CEILING;
            }
        }
        if !self.obstacles.is_empty() {
            let inverse = Vector3::new(1.0 / ray.x, 1.0 / ray.y, 1.0 / ray.z);
            for (lo, hi) in &self.obstacles {
                if let Some(t) = slab_hit(origin, &inverse, lo, hi) {
                    if t < nearest {
                        nearest = t;
                        value = OBSTACLE;
                    }
                }
            }
        }
        value
    }

    /// The wall at (`right`, `up`) metres from the tag centre: the tag's cells, or bare wall.
    fn wall_at(&self, right: f64, up: f64) -> f64 {
        let half = self.cell_m * self.pattern.cells as f64 / 2.0;
        let per_cell = 1.0 / self.cell_m;
        let col = (right + half) * per_cell;
        let row = (half - up) * per_cell;
        let n = self.pattern.cells as f64;
        // In range, truncation is floor.
        if !(col >= 0.0 && row >= 0.0 && col < n && row < n) {
            return WALL;
        }
        if self.pattern.is_white(col as usize, row as usize) {
            TAG_WHITE
        } else {
            TAG_BLACK
        }
    }
}

/// Distance along a ray (given by its component-wise inverse) to an axis-aligned box, if the
/// ray enters it ahead of `origin`. Infinite inverses (axis-parallel rays) work as IEEE intends.
pub(crate) fn slab_hit(
    origin: &Vector3<f64>,
    inverse: &Vector3<f64>,
    lo: &Vector3<f64>,
    hi: &Vector3<f64>,
) -> Option<f64> {
    let (mut near, mut far) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        let (a, b) = (
            (lo[k] - origin[k]) * inverse[k],
            (hi[k] - origin[k]) * inverse[k],
        );
        near = near.max(a.min(b));
        far = far.min(a.max(b));
    }
    (near <= far && near > 0.0).then_some(near)
}

/// Separable Gaussian blur in place (edges clamp).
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
    let mut padded = vec![0f32; w.max(h) + 2 * radius];
    // Rows: copy into a clamped, padded line, then a straight convolution.
    for y in 0..h {
        let row = &image[y * w..(y + 1) * w];
        pad(row, radius, &mut padded);
        convolve(
            &padded[..w + 2 * radius],
            &kernel,
            &mut scratch[y * w..(y + 1) * w],
        );
    }
    // Columns: the same through a gathered column.
    let mut column = vec![0f32; h];
    let mut out = vec![0f32; h];
    for x in 0..w {
        for y in 0..h {
            column[y] = scratch[y * w + x];
        }
        pad(&column, radius, &mut padded);
        convolve(&padded[..h + 2 * radius], &kernel, &mut out);
        for y in 0..h {
            image[y * w + x] = out[y];
        }
    }
}

fn pad(line: &[f32], radius: usize, padded: &mut [f32]) {
    let (first, last) = (line[0], line[line.len() - 1]);
    padded[..radius].fill(first);
    padded[radius..radius + line.len()].copy_from_slice(line);
    padded[radius + line.len()..radius * 2 + line.len()].fill(last);
}

fn convolve(padded: &[f32], kernel: &[f32], out: &mut [f32]) {
    for (i, o) in out.iter_mut().enumerate() {
        *o = padded[i..i + kernel.len()]
            .iter()
            .zip(kernel)
            .map(|(p, k)| p * k)
            .sum();
    }
}

/// A standard normal sample from two uniforms (Box–Muller, one of the pair).
#[inline]
pub(crate) fn standard_normal(rng: &mut impl Rng) -> f32 {
    let u1: f32 = rng.random::<f32>().max(1e-7);
    let u2: f32 = rng.random::<f32>();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}
