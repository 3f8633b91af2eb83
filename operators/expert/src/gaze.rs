//! The scripted pilot's eyes: where a person flying by the first-person view looks, as an eye
//! tracker would report it, with the truth beside it. The patterns are the thesis's (§4.4,
//! Figs 4.6–4.9): the tag fixated while it is in view ("target fixation"), now and then a look
//! at a near obstacle ("obstacle fixation"; between several, "saccade"), and while the tag is out
//! of view a look to the side the pilot turns to ("motion leading"). Fixations last 0.3–1 s and
//! follow their point as the image moves; saccades take a minimum-jerk path in 20 ms + 100 ms per
//! image width; blinks come at random (0.1–0.3 s, no sample valid); each sample has noise.

use hitl_pinhole::{Camera, CameraParams};
use hitl_schemas::{FilteredGaze, Gaze, GazeLabel, Header, Pose};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use schemars::JsonSchema;
use serde::Deserialize;

/// An obstacle further than this (m) draws no look.
const NEAR_OBSTACLE_M: f64 = 3.0;
/// How long a fixation lasts, seconds.
const FIXATION_S: std::ops::Range<f64> = 0.3..1.0;
/// How long a blink lasts, seconds.
const BLINK_S: std::ops::Range<f64> = 0.1..0.3;
/// While the tag is in view, the share of looks that go to it rather than to a near obstacle.
const TAG_SHARE: f64 = 0.75;
/// A fixated point moving faster than this across the image (widths per second; 9 °/s on the
/// thesis's screen) is followed in smooth pursuit, labelled so in the truth.
const PURSUIT_WIDTHS_S: f64 = 0.2;
/// How far the eye lags a point it follows (a first-order lag, seconds).
const PURSUIT_LAG_S: f64 = 0.05;
/// Where a motion-leading look lands, from the image's edge (normalised).
const SIDE_MARGIN: f64 = 0.15;

/// The script's settings (checked by the params).
#[derive(Debug, Clone)]
pub struct GazeConfig {
    /// The camera the image comes from (the sim's `params.camera`).
    pub camera: CameraParams,
    /// Per-sample noise, standard deviation in normalised image units.
    pub noise: f64,
    pub blink_rate_hz: f64,
    pub seed: u64,
}

/// The camera the pilot watches, as the sim's `params.camera` has it (its rate aside: the
/// script needs only where things land in the image).
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct WatchedCamera {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: Option<f64>,
    pub cy: Option<f64>,
    pub pitch_down_deg: f64,
}

impl Default for WatchedCamera {
    fn default() -> Self {
        let sim = CameraParams::default();
        WatchedCamera {
            width: sim.width,
            height: sim.height,
            fx: sim.fx,
            fy: sim.fy,
            cx: sim.cx,
            cy: sim.cy,
            pitch_down_deg: sim.pitch_down_deg,
        }
    }
}

impl WatchedCamera {
    pub fn params(&self) -> CameraParams {
        CameraParams {
            width: self.width,
            height: self.height,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            pitch_down_deg: self.pitch_down_deg,
            ..CameraParams::default()
        }
    }
}

/// What the eyes aim at.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Look {
    Tag,
    Obstacle,
    /// The image's left (`true`) or right side.
    Side(bool),
}

#[derive(Debug, Clone, Copy)]
enum Plan {
    Fixate {
        on: Look,
        until_ns: u64,
        /// A person's fixation sits a little off its point, steadily.
        offset: [f64; 2],
        number: u64,
    },
    Saccade {
        from: [f64; 2],
        to: Look,
        start_ns: u64,
        end_ns: u64,
    },
}

pub struct Gazer {
    camera: CameraParams,
    noise: Normal<f64>,
    blink_rate_hz: f64,
    rng: ChaCha8Rng,
    plan: Option<Plan>,
    fixations: u64,
    blink_until_ns: u64,
    last_ns: Option<u64>,
    /// Where the eyes were at the last valid sample.
    last_at: [f64; 2],
    /// When the eye last followed its fixation's point, and where it was then.
    followed: Option<(u64, [f64; 2])>,
    pose: Option<Pose>,
    target: Option<Pose>,
    obstacle: Option<Pose>,
}

impl Gazer {
    /// `None` when the noise is no standard deviation (the params check it first).
    pub fn new(config: &GazeConfig) -> Option<Self> {
        Some(Gazer {
            camera: config.camera,
            noise: Normal::new(0.0, config.noise).ok()?,
            blink_rate_hz: config.blink_rate_hz,
            rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x6761_7a65),
            plan: None,
            fixations: 0,
            blink_until_ns: 0,
            last_ns: None,
            last_at: [0.5, 0.5],
            followed: None,
            pose: None,
            target: None,
            obstacle: None,
        })
    }

    /// The vehicle's pose, as the pilot accepted it.
    pub fn pose(&mut self, pose: &Pose) {
        self.pose = Some(pose.clone());
    }

    pub fn target(&mut self, target: &Pose) {
        self.target = Some(target.clone());
    }

    pub fn obstacle(&mut self, obstacle: &Pose) {
        self.obstacle = Some(obstacle.clone());
    }

    /// Every sample due by `now_ns` at `period_ns` apart, stamped on that regular clock as a
    /// tracker stamps its samples (a late timer makes no uneven gap: its samples come at once).
    /// At most a second's worth: a loop stalled longer resumes from now.
    pub fn due(&mut self, now_ns: u64, period_ns: u64) -> Vec<(Gaze, FilteredGaze)> {
        let period_ns = period_ns.max(1);
        let mut next = self
            .last_ns
            .map_or(now_ns, |last| last.saturating_add(period_ns));
        if now_ns.saturating_sub(next) > 1_000_000_000 {
            next = now_ns;
        }
        let mut samples = Vec::new();
        while next <= now_ns {
            samples.push(self.sample(next));
            next = next.saturating_add(period_ns);
        }
        samples
    }

    /// The tracker's sample at `now_ns` and the truth about it, stamped alike.
    pub fn sample(&mut self, now_ns: u64) -> (Gaze, FilteredGaze) {
        let dt_s = self
            .last_ns
            .map_or(0.0, |last| now_ns.saturating_sub(last) as f64 * 1e-9);
        self.last_ns = Some(now_ns);
        let header = Header {
            stamp_ns: now_ns,
            ..Header::default()
        };
        if now_ns < self.blink_until_ns || self.blinks(dt_s, now_ns) {
            // After a blink the eyes settle again: a new fixation.
            self.plan = None;
            return invalid(header);
        }
        let (at, label, fixation) = self.aim(now_ns);
        self.last_at = at;
        let noisy = |v: f64, rng: &mut ChaCha8Rng, noise: &Normal<f64>| {
            (v + noise.sample(rng)).clamp(0.0, 1.0) as f32
        };
        let x = noisy(at[0], &mut self.rng, &self.noise);
        let y = noisy(at[1], &mut self.rng, &self.noise);
        let gaze = Gaze {
            header,
            x,
            y,
            valid: true,
            confidence: 1.0,
        };
        let truth = FilteredGaze {
            header,
            x,
            y,
            valid: true,
            label,
            fixation,
            velocity_deg_s: 0.0,
        };
        (gaze, truth)
    }

    /// Whether a blink starts now (a Poisson process at `blink_rate_hz`).
    fn blinks(&mut self, dt_s: f64, now_ns: u64) -> bool {
        let chance = 1.0 - (-self.blink_rate_hz * dt_s).exp();
        if self.rng.random::<f64>() >= chance {
            return false;
        }
        let blink_s = self.rng.random_range(BLINK_S);
        self.blink_until_ns = now_ns.saturating_add((blink_s * 1e9) as u64);
        true
    }

    /// Where the eyes are now, and what they are doing.
    fn aim(&mut self, now_ns: u64) -> ([f64; 2], GazeLabel, u64) {
        // Each pass settles one plan; a side is always in view, so a few passes find a point.
        for _ in 0..8 {
            match self.plan {
                Some(Plan::Fixate {
                    on,
                    until_ns,
                    offset,
                    number,
                }) if now_ns < until_ns => match self.point(on) {
                    Some(p) => {
                        let (eye, label) = self.follow(now_ns, p);
                        return ([eye[0] + offset[0], eye[1] + offset[1]], label, number);
                    }
                    // Its point left the view: look elsewhere.
                    None => self.plan = self.saccade_from(now_ns, self.last_at),
                },
                Some(Plan::Saccade {
                    from,
                    to,
                    start_ns,
                    end_ns,
                }) if now_ns < end_ns => {
                    let Some(target) = self.point(to) else {
                        self.plan = self.saccade_from(now_ns, self.last_at);
                        continue;
                    };
                    let tau = (now_ns - start_ns) as f64 / (end_ns - start_ns).max(1) as f64;
                    let s = minimum_jerk(tau);
                    let at = [
                        from[0] + (target[0] - from[0]) * s,
                        from[1] + (target[1] - from[1]) * s,
                    ];
                    return (at, GazeLabel::Saccade, 0);
                }
                Some(Plan::Saccade { to, .. }) => self.plan = Some(self.fixate(now_ns, to)),
                Some(Plan::Fixate { .. }) => self.plan = self.saccade_from(now_ns, self.last_at),
                None => {
                    let look = self.choose();
                    self.plan = Some(self.fixate(now_ns, look));
                }
            }
        }
        (self.last_at, GazeLabel::Unclassified, 0)
    }

    /// Where the eye is at `now_ns` while it follows point `p`, and whether that is pursuit.
    /// The image changes in steps (a frame, a pose at a time); the eye follows smoothly, a
    /// first-order lag of `PURSUIT_LAG_S` behind the point.
    fn follow(&mut self, now_ns: u64, p: [f64; 2]) -> ([f64; 2], GazeLabel) {
        let (eye, label) = match self.followed {
            Some((then, eye)) => {
                let dt_s = now_ns.saturating_sub(then) as f64 * 1e-9;
                let k = 1.0 - (-dt_s / PURSUIT_LAG_S).exp();
                let next = [eye[0] + (p[0] - eye[0]) * k, eye[1] + (p[1] - eye[1]) * k];
                let moved = (next[0] - eye[0]).hypot(next[1] - eye[1]);
                let pursuit = dt_s > 0.0 && moved > PURSUIT_WIDTHS_S * dt_s;
                (
                    next,
                    if pursuit {
                        GazeLabel::Pursuit
                    } else {
                        GazeLabel::Fixation
                    },
                )
            }
            None => (p, GazeLabel::Fixation),
        };
        self.followed = Some((now_ns, eye));
        (eye, label)
    }

    fn fixate(&mut self, now_ns: u64, on: Look) -> Plan {
        self.followed = None;
        self.fixations += 1;
        let fixation_s = self.rng.random_range(FIXATION_S);
        let mut offset = || self.rng.random_range(-0.01..0.01);
        Plan::Fixate {
            on,
            until_ns: now_ns.saturating_add((fixation_s * 1e9) as u64),
            offset: [offset(), offset()],
            number: self.fixations,
        }
    }

    fn saccade_from(&mut self, now_ns: u64, from: [f64; 2]) -> Option<Plan> {
        let to = self.choose();
        let target = self.point(to)?;
        let distance = (target[0] - from[0]).hypot(target[1] - from[1]);
        let duration_ns = ((0.02 + 0.1 * distance) * 1e9) as u64;
        Some(Plan::Saccade {
            from,
            to,
            start_ns: now_ns,
            end_ns: now_ns.saturating_add(duration_ns),
        })
    }

    /// The next thing to look at: the tag mostly while it is in view, a near obstacle now and
    /// then, the side the pilot turns to while the tag is out of view.
    fn choose(&mut self) -> Look {
        let tag = self.point(Look::Tag).is_some();
        let obstacle = self.point(Look::Obstacle).is_some();
        match (tag, obstacle) {
            (true, true) if self.rng.random::<f64>() >= TAG_SHARE => Look::Obstacle,
            (true, _) => Look::Tag,
            (false, true) if self.rng.random::<bool>() => Look::Obstacle,
            (false, _) => Look::Side(self.tag_is_left()),
        }
    }

    /// Where `look` is in the image now (normalised), if it is in view.
    fn point(&self, look: Look) -> Option<[f64; 2]> {
        match look {
            Look::Side(left) => Some([if left { SIDE_MARGIN } else { 1.0 - SIDE_MARGIN }, 0.5]),
            Look::Tag => self.project(self.target.as_ref()?, f64::INFINITY),
            Look::Obstacle => self.project(self.obstacle.as_ref()?, NEAR_OBSTACLE_M),
        }
    }

    fn project(&self, thing: &Pose, within_m: f64) -> Option<[f64; 2]> {
        let pose = self.pose.as_ref()?;
        let position = Vector3::from(pose.position_m);
        let point = Vector3::from(thing.position_m);
        if (point - position).norm() > within_m {
            return None;
        }
        let camera = Camera::posed(&self.camera, position, yaw_of(pose.orientation));
        let uv = camera.project(&point)?;
        let (w, h) = (f64::from(self.camera.width), f64::from(self.camera.height));
        let at = [uv.x / w, uv.y / h];
        at.iter().all(|v| (0.0..=1.0).contains(v)).then_some(at)
    }

    /// Whether the tag is to the vehicle's left (a positive yaw turns to it).
    fn tag_is_left(&self) -> bool {
        let (Some(pose), Some(target)) = (&self.pose, &self.target) else {
            return true;
        };
        let to = Vector3::from(target.position_m) - Vector3::from(pose.position_m);
        let bearing = to.y.atan2(to.x) - yaw_of(pose.orientation);
        bearing.sin() > 0.0
    }
}

fn invalid(header: Header) -> (Gaze, FilteredGaze) {
    let gaze = Gaze {
        header,
        valid: false,
        ..Gaze::default()
    };
    let truth = FilteredGaze {
        header,
        valid: false,
        label: GazeLabel::Invalid,
        ..FilteredGaze::default()
    };
    (gaze, truth)
}

/// The minimum-jerk position profile over `tau` in [0, 1]: the bell-shaped speed of a saccade.
fn minimum_jerk(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)
}

fn yaw_of(q: [f64; 4]) -> f64 {
    UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
        .euler_angles()
        .2
}

#[cfg(test)]
mod tests {
    use super::*;

    const PERIOD_NS: u64 = 8_333_333;

    fn gazer(blink_rate_hz: f64) -> Gazer {
        Gazer::new(&GazeConfig {
            camera: CameraParams::default(),
            noise: 0.0,
            blink_rate_hz,
            seed: 7,
        })
        .unwrap()
    }

    fn at(position_m: [f64; 3]) -> Pose {
        Pose {
            position_m,
            orientation: [1.0, 0.0, 0.0, 0.0],
            ..Pose::default()
        }
    }

    fn run(gazer: &mut Gazer, seconds: f64) -> Vec<(Gaze, FilteredGaze)> {
        let n = (seconds * 1e9 / PERIOD_NS as f64) as u64;
        (1..=n).map(|i| gazer.sample(i * PERIOD_NS)).collect()
    }

    #[test]
    fn a_tag_in_view_is_fixated_where_the_camera_sees_it() {
        let mut gazer = gazer(0.0);
        gazer.pose(&at([0.0, 0.0, 1.0]));
        gazer.target(&at([4.0, 0.0, 1.0]));
        let samples = run(&mut gazer, 10.0);
        let fixated: Vec<_> = samples
            .iter()
            .filter(|(_, truth)| truth.label == GazeLabel::Fixation)
            .collect();
        // Only the tag to look at: fixations on it, within their steady offset, and between
        // them the short corrective saccades of a new fixation on the same point.
        assert!(
            fixated.len() * 10 >= samples.len() * 9,
            "{} of {}",
            fixated.len(),
            samples.len()
        );
        for (gaze, _) in fixated {
            assert!(
                (gaze.x - 0.5).abs() <= 0.011 && (gaze.y - 0.5).abs() <= 0.011,
                "{gaze:?}"
            );
        }
        let numbers: std::collections::BTreeSet<u64> =
            samples.iter().map(|(_, t)| t.fixation).collect();
        assert!(numbers.len() >= 10, "one fixation per 0.3–1 s: {numbers:?}");
    }

    #[test]
    fn out_of_view_it_leads_to_the_side_the_tag_is_on() {
        let mut gazer = gazer(0.0);
        gazer.pose(&at([0.0, 0.0, 1.0]));
        gazer.target(&at([0.0, 4.0, 1.0])); // on the left, outside the 65° view
        let samples = run(&mut gazer, 2.0);
        for (gaze, truth) in samples {
            if truth.label == GazeLabel::Fixation {
                assert!((gaze.x - SIDE_MARGIN as f32).abs() <= 0.011, "{gaze:?}");
            }
        }
    }

    #[test]
    fn blinks_are_invalid_and_labelled_so() {
        let mut gazer = gazer(1.0);
        gazer.pose(&at([0.0, 0.0, 1.0]));
        gazer.target(&at([4.0, 0.0, 1.0]));
        let samples = run(&mut gazer, 30.0);
        let blinks = samples.iter().filter(|(g, _)| !g.valid).count();
        // About one blink a second of 0.1–0.3 s: 10–30 % of the samples.
        assert!(
            (samples.len() / 20..samples.len() / 2).contains(&blinks),
            "{blinks}"
        );
        for (gaze, truth) in &samples {
            assert_eq!(gaze.valid, truth.label != GazeLabel::Invalid);
            assert_eq!(gaze.header.stamp_ns, truth.header.stamp_ns);
        }
    }

    #[test]
    fn a_near_obstacle_draws_looks_with_saccades_between() {
        let mut gazer = gazer(0.0);
        gazer.pose(&at([0.0, 0.0, 1.0]));
        gazer.target(&at([6.0, 0.0, 1.0]));
        gazer.obstacle(&at([2.0, -0.6, 1.0]));
        let samples = run(&mut gazer, 30.0);
        let right = samples
            .iter()
            .filter(|(g, t)| t.label == GazeLabel::Fixation && g.x > 0.6);
        assert!(
            right.count() > 100,
            "the obstacle on the right is looked at"
        );
        assert!(samples.iter().any(|(_, t)| t.label == GazeLabel::Saccade));
    }
}
