//! The scripted human, without I/O: fed episode events, poses and the time, it says what the
//! gamepad would report. Poses it cannot make sense of are refused (the caller counts them);
//! whatever arrives, every `HumanInput` it gives is finite. The property tests in
//! `human/props.rs` feed it anything.

use std::collections::VecDeque;

use hitl_schemas::{EpisodeEvent, EpisodeEventKind, EpisodeKind, Header, HumanInput, Pose};
use nalgebra::{Quaternion, UnitQuaternion, Vector2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::{
    params::Config,
    pilot::{decide_around, Situation, Sticks, Style},
    route::Router,
    supervisor::Supervisor,
    ExpertError,
};

#[cfg(test)]
mod props;

/// Poses kept for the reaction delay: a few seconds at any pose rate.
const HISTORY: usize = 1000;
/// Ground truth further out than this (m) is a broken peer, not a room: beyond it the
/// geometry's differences overflow into infinities.
pub const MAX_POSITION_M: f64 = 1e6;
/// A unit quaternion, give or take rounding in whoever made it.
const UNIT_TOLERANCE: f64 = 1e-3;
/// A pose stamped further ahead of this clock than this (ns) is refused: it would never be
/// old enough to perceive and would hold up every pose after it.
pub const MAX_AHEAD_NS: u64 = 1_000_000_000;

/// Why a pose was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Absurd {
    #[error("{field} is not finite")]
    NonFinite { field: &'static str },
    #[error("{field} is {value} m from the origin (at most {MAX_POSITION_M})")]
    TooFar { field: &'static str, value: f64 },
    #[error("orientation is not a unit quaternion (norm {norm})")]
    NotUnit { norm: f64 },
    #[error("stamped {ahead_s:.3} s ahead of this clock")]
    Ahead { ahead_s: f64 },
}

#[derive(Debug)]
pub struct ScriptedHuman {
    style: Style,
    bearing_noise: Normal<f64>,
    lateral_noise: Normal<f64>,
    rng: ChaCha8Rng,
    reaction_ns: u64,
    supervise: bool,
    supervisor: Supervisor,
    /// The way round obstacles.
    router: Router,
    /// Poses in arrival order, stamps never decreasing.
    seen: VecDeque<Pose>,
    target: Option<Pose>,
    obstacle: Option<Pose>,
    /// The running episode's kind; `None` between episodes (hands off).
    episode: Option<EpisodeKind>,
}

impl ScriptedHuman {
    /// A pilot flying `episode` until told otherwise (`None`: waiting for an episode).
    pub fn new(config: &Config, episode: Option<EpisodeKind>) -> Result<Self, ExpertError> {
        let noise = |field: &'static str, std: f64| {
            Normal::new(0.0, std).map_err(|source| ExpertError::Noise { field, source })
        };
        Ok(ScriptedHuman {
            style: config.style,
            bearing_noise: noise("bearing_noise_deg", config.bearing_noise_rad)?,
            lateral_noise: noise("lateral_noise_m", config.lateral_noise_m)?,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            reaction_ns: config.reaction_ns,
            supervise: config.supervise,
            supervisor: Supervisor::new(config.thresholds),
            router: Router::new(config.clearance_m),
            seen: VecDeque::new(),
            target: None,
            obstacle: None,
            episode,
        })
    }

    /// The live params changed (`hitl-flow param set`): how it flies and when it takes over,
    /// from the next stick on. Noise, seed and reaction time stay as it started (not live).
    pub fn retune(&mut self, config: &Config) {
        self.style = config.style;
        self.supervise = config.supervise;
        self.supervisor.retune(config.thresholds);
    }

    /// An episode started or ended: fly it the way its kind asks, or keep hands off.
    pub fn episode(&mut self, event: &EpisodeEvent) {
        match event.kind {
            EpisodeEventKind::Started => self.episode = Some(event.episode_kind),
            EpisodeEventKind::Ended | EpisodeEventKind::Discarded => self.episode = None,
            EpisodeEventKind::InterventionStarted
            | EpisodeEventKind::InterventionEnded
            | EpisodeEventKind::Saved => return,
        }
        self.supervisor.reset();
        self.router.reset();
        self.seen.clear();
    }

    /// The vehicle's ground-truth pose, arrived at `now_ns`.
    pub fn pose(&mut self, pose: Pose, now_ns: u64) -> Result<(), Absurd> {
        located("position_m", &pose)?;
        oriented(&pose)?;
        let ahead_ns = pose.header.stamp_ns.saturating_sub(now_ns);
        if ahead_ns > MAX_AHEAD_NS {
            return Err(Absurd::Ahead {
                ahead_s: ahead_ns as f64 * 1e-9,
            });
        }
        // Stamps going back: the sim restarted or its clock stepped. What was seen before is
        // of another timeline; start over rather than perceive out of order.
        if self
            .seen
            .back()
            .is_some_and(|last| pose.header.stamp_ns < last.header.stamp_ns)
        {
            self.seen.clear();
        }
        self.seen.push_back(pose);
        if self.seen.len() > HISTORY {
            self.seen.pop_front();
        }
        Ok(())
    }

    /// The tag's ground-truth pose.
    pub fn target(&mut self, target: Pose) -> Result<(), Absurd> {
        located("position_m", &target)?;
        oriented(&target)?;
        self.target = Some(target);
        Ok(())
    }

    /// The nearest obstacle point (only its position counts).
    pub fn obstacle(&mut self, obstacle: Pose) -> Result<(), Absurd> {
        located("position_m", &obstacle)?;
        self.obstacle = Some(obstacle);
        Ok(())
    }

    /// What the gamepad reports at `now_ns`.
    pub fn tick(&mut self, now_ns: u64) -> HumanInput {
        let (sticks, deadman) = self.sticks(now_ns);
        HumanInput {
            header: Header::default(),
            axes: vec![sticks[0], sticks[1], 0.0, sticks[2]],
            buttons: vec![],
            deadman,
            estop: false,
            chain: Default::default(),
        }
    }

    fn sticks(&mut self, now_ns: u64) -> (Sticks, bool) {
        let perceived_pose = self.perceive(now_ns);
        let obstacle_m = perceived_pose
            .as_ref()
            .zip(self.obstacle.as_ref())
            .map(|(p, o)| (Vector3::from(o.position_m) - Vector3::from(p.position_m)).norm());
        let perceived = perceived_pose
            .as_ref()
            .zip(self.target.as_ref())
            .map(|(pose, target)| situation(pose, target));
        let obstacle = self.obstacle.as_ref().map(|o| Vector3::from(o.position_m));
        let (style, rng, router) = (&self.style, &mut self.rng, &mut self.router);
        let (bearing_noise, lateral_noise) = (&self.bearing_noise, &self.lateral_noise);
        let mut fly = |s: &Situation| {
            let noise = (bearing_noise.sample(rng), lateral_noise.sample(rng));
            let detour = router.steer(s, obstacle);
            decide_around(style, s, &detour, noise)
        };
        match (self.episode, perceived) {
            (Some(EpisodeKind::Demonstration), Some(s)) => (fly(&s), false),
            (Some(EpisodeKind::Rollout), Some(s)) => {
                if self.supervise && self.supervisor.update(&s, obstacle_m, now_ns) {
                    (fly(&s), false)
                } else {
                    ([0.0; 3], true)
                }
            }
            (Some(EpisodeKind::Rollout), None) => ([0.0; 3], true),
            _ => ([0.0; 3], false),
        }
    }

    /// What the pilot perceives at `now_ns`: the newest pose at least the reaction time old.
    fn perceive(&mut self, now_ns: u64) -> Option<Pose> {
        let reaction_ns = self.reaction_ns;
        let old_enough = |p: &Pose| p.header.stamp_ns.saturating_add(reaction_ns) <= now_ns;
        while self.seen.len() > 1 && self.seen.get(1).is_some_and(old_enough) {
            self.seen.pop_front();
        }
        self.seen.front().filter(|p| old_enough(p)).cloned()
    }
}

fn located(field: &'static str, pose: &Pose) -> Result<(), Absurd> {
    let p = pose.position_m;
    if !p.iter().all(|c| c.is_finite()) {
        return Err(Absurd::NonFinite { field });
    }
    let value = Vector3::from(p).norm();
    if value > MAX_POSITION_M {
        return Err(Absurd::TooFar { field, value });
    }
    Ok(())
}

fn oriented(pose: &Pose) -> Result<(), Absurd> {
    let q = pose.orientation;
    if !q.iter().all(|c| c.is_finite()) {
        return Err(Absurd::NonFinite {
            field: "orientation",
        });
    }
    let norm = q.iter().map(|c| c * c).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > UNIT_TOLERANCE {
        return Err(Absurd::NotUnit { norm });
    }
    Ok(())
}

fn situation(pose: &Pose, target: &Pose) -> Situation {
    let yaw_of = |q: [f64; 4]| {
        UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3]))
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
