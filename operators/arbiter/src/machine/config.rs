//! What the arbiter is told before it starts.

use hitl_schemas::EpisodeKind;

const MS: u64 = 1_000_000;

/// The vehicle's full rates: a stick (or policy action) of 1 commands these.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Forward, left, up.
    pub max_velocity_m_s: [f64; 3],
    pub max_yaw_rate_rad_s: f64,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            max_velocity_m_s: [1.5, 1.5, 1.0],
            max_yaw_rate_rad_s: std::f64::consts::FRAC_PI_2,
        }
    }
}

impl Limits {
    /// Non-finite or negative limits become 0 (that axis cannot move the vehicle).
    pub fn sanitised(self) -> Limits {
        let ok = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
        Limits {
            max_velocity_m_s: self.max_velocity_m_s.map(ok),
            max_yaw_rate_rad_s: ok(self.max_yaw_rate_rad_s),
        }
    }
}

/// How the arbiter learns that an episode's data is saved (what `Sleep` waits for).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SaveAck {
    /// Wait for [`Input::Saved`](super::Input::Saved) with the episode's id, at most
    /// `timeout_ns` after the episode ended: a recorder that died for good must not hold the
    /// experiment in `Sleep` for ever (`SaveTimedOut`, warned about by the shell).
    Input { timeout_ns: u64 },
    /// Assume the data saved this long (ns) after the episode ended.
    Delay(u64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Demonstration: the human flies throughout. Rollout: the policy flies while the deadman
    /// is held.
    pub episode_kind: EpisodeKind,
    /// No human input this long → `Failsafe`.
    pub human_timeout_ns: u64,
    /// Policy output older than this is stale.
    pub policy_timeout_ns: u64,
    /// No vehicle state this long → `Failsafe`.
    pub vehicle_timeout_ns: u64,
    /// A stick (any axis) past this fraction of full deflection while `Autonomous` is a
    /// takeover. Kept within 0..=0.99 (a threshold a stick cannot pass would make takeover
    /// impossible); not finite → 0.3.
    pub override_threshold: f32,
    /// `Failsafe` hovers this long, then lands.
    pub failsafe_land_after_ns: u64,
    /// A `Failsafe` ends by itself once what failed has been fresh without a break for this
    /// long (`Trigger::LinksRestored`): the human and the vehicle after a stale link; the human,
    /// the vehicle and the policy after a stale policy. Any value works: 0 leaves on the first
    /// step all are fresh again, `u64::MAX` never (only a stick then).
    pub link_recover_ns: u64,
    /// `EpisodeEnd` hovers this long before `Repositioning`.
    pub end_hold_ns: u64,
    /// `Some(d)`: start the experiment (`d` after the arbiter starts) and each next episode (`d`
    /// after entering `Repositioning`) without the start button — for scripted flows.
    /// `None`: wait for the human's start button.
    pub auto_start_after_ns: Option<u64>,
    /// Send `Started` again this often while the vehicle (and, with `task_confirms`, the task)
    /// has not confirmed the episode id.
    pub restart_after_ns: u64,
    /// A task judges the episodes and reports on them (its status is wired): `Started` is sent
    /// again until the task, too, names the episode — a task that subscribed after the first
    /// `Started` would otherwise never judge it and the episode would run until the end button.
    pub task_confirms: bool,
    pub save_ack: SaveAck,
    pub limits: Limits,
    /// The id of the first episode; each next one adds 1.
    pub first_episode: u64,
}

impl Default for Config {
    fn default() -> Config {
        Config {
            episode_kind: EpisodeKind::Demonstration,
            human_timeout_ns: 150 * MS,
            policy_timeout_ns: 200 * MS,
            vehicle_timeout_ns: 500 * MS,
            override_threshold: 0.3,
            failsafe_land_after_ns: 2_000 * MS,
            link_recover_ns: 500 * MS,
            end_hold_ns: 500 * MS,
            auto_start_after_ns: None,
            restart_after_ns: 1_000 * MS,
            task_confirms: false,
            save_ack: SaveAck::Input {
                timeout_ns: 10_000_000_000,
            },
            limits: Limits::default(),
            first_episode: 1,
        }
    }
}

impl Config {
    /// The config the machine runs with: limits and threshold made safe to use. Durations need
    /// nothing: every `u64` is usable, as every age and timer uses saturating arithmetic.
    pub fn sanitised(self) -> Config {
        let threshold = if self.override_threshold.is_finite() {
            self.override_threshold.clamp(0.0, 0.99)
        } else {
            0.3
        };
        Config {
            override_threshold: threshold,
            limits: self.limits.sanitised(),
            ..self
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_becomes_safe() {
        let config = Config {
            override_threshold: f32::NAN,
            limits: Limits {
                max_velocity_m_s: [f64::NAN, -1.0, f64::INFINITY],
                max_yaw_rate_rad_s: 2.0,
            },
            ..Config::default()
        }
        .sanitised();
        assert_eq!(config.override_threshold, 0.3);
        assert_eq!(config.limits.max_velocity_m_s, [0.0; 3]);
        assert_eq!(config.limits.max_yaw_rate_rad_s, 2.0);
        let high = Config {
            override_threshold: 7.0,
            ..Config::default()
        };
        assert_eq!(high.sanitised().override_threshold, 0.99);
    }
}
