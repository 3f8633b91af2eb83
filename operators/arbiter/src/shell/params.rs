//! The arbiter's params and every rule on them: `hitl-flow check` and the running operator
//! (the SDK calls `Operator::configure` before `run`) both go through [`settings`], and `run`
//! gets the [`Settings`] it made, so what passes the check is what runs.

use std::time::Duration;

use hitl_schemas::EpisodeKind;
use hitl_sdk::{rate_param, seconds_param, ParamsError};
use schemars::JsonSchema;
use serde::Deserialize;

use crate::machine::{Config, Limits, SaveAck};

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// `demonstration`: the human flies every episode. `rollout`: the policy flies while the
    /// deadman is held; the human takes over by releasing it or pushing a stick.
    pub episode_kind: EpisodeKind,
    /// Commands and `ControlTick`s per second (the vehicle's watchdog sees them as heartbeat).
    pub control_hz: f64,
    /// No human input for this long (seconds) → failsafe.
    pub human_timeout_s: f64,
    /// A policy action older than this (seconds) never drives.
    pub policy_timeout_s: f64,
    /// No vehicle state for this long (seconds) → failsafe.
    pub vehicle_timeout_s: f64,
    /// A stick past this fraction of full deflection takes control from the policy.
    pub override_threshold: f32,
    /// Failsafe hovers this long (seconds), then lands.
    pub failsafe_land_s: f64,
    /// A failsafe ends by itself once what failed (the human's or the vehicle's link, or the
    /// policy) has been heard again, with the rest, without a break for this long (seconds).
    pub link_recover_s: f64,
    /// After an episode ends, hover this long (seconds) before repositioning.
    pub end_hold_s: f64,
    /// Start the experiment, and each next episode this long (seconds) after repositioning
    /// began, without the human's start button (scripted flows). Absent: wait for the button.
    pub auto_start_s: Option<f64>,
    /// Repeat an episode's start this often (seconds) until the vehicle (and, where the task's
    /// status is wired, the task) confirms it.
    pub restart_after_s: f64,
    /// Without a `saved` input: assume an episode's data is saved this long (seconds) after
    /// its end.
    pub save_delay_s: f64,
    /// With a `saved` input: go on this long (seconds) after an episode's end even without its
    /// acknowledgement, with a warning — a recorder gone for good must not stall the experiment
    /// in `Sleep`.
    pub save_timeout_s: f64,
    /// Full stick in m/s (forward, left, up): the vehicle's limits.
    pub max_velocity_m_s: [f64; 3],
    /// Full yaw stick in degrees per second.
    pub max_yaw_rate_deg_s: f64,
    /// Id of the first episode.
    pub first_episode: u64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            episode_kind: EpisodeKind::Rollout,
            control_hz: 50.0,
            human_timeout_s: 0.25,
            policy_timeout_s: 0.25,
            vehicle_timeout_s: 0.5,
            override_threshold: 0.3,
            failsafe_land_s: 2.0,
            link_recover_s: 0.5,
            end_hold_s: 0.5,
            auto_start_s: None,
            restart_after_s: 1.0,
            save_delay_s: 0.5,
            save_timeout_s: 10.0,
            max_velocity_m_s: [1.5, 1.5, 1.0],
            max_yaw_rate_deg_s: 90.0,
            first_episode: 1,
        }
    }
}

/// Which of the arbiter's optional inputs the flow wires: the part of the machine's config
/// that the params alone cannot say.
#[derive(Debug, Clone, Copy, Default)]
pub struct Wired {
    /// The recorder's acknowledgements: `Sleep` waits for them.
    pub saved: bool,
    /// The task's status: `Started` is re-sent until the task reports on the episode.
    pub task: bool,
}

/// What the arbiter runs with, from its checked params.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// The machine's config as if no `saved` input were wired ([`Settings::machine`]).
    machine: Config,
    /// With a `saved` input: how long to wait for its acknowledgement.
    save_timeout_ns: u64,
    /// Between `ControlTick`s (and heartbeat commands).
    pub(super) tick_period: Duration,
    /// The human's input is acted on once and only this fresh (`human_timeout_s`: an older
    /// one is no fresher than none).
    pub(super) human_max_age: Duration,
}

impl Settings {
    /// The machine's config. How it learns that an episode's data is saved depends on the
    /// wiring, which the params cannot know (`hitl-flow check` sees params alone): with a
    /// `saved` input it waits for the recorder's acknowledgement, at most `save_timeout_s`;
    /// without one it assumes the data saved `save_delay_s` after the episode's end.
    pub(super) fn machine(&self, wired: Wired) -> Config {
        let mut config = self.machine;
        config.task_confirms = wired.task;
        if wired.saved {
            config.save_ack = SaveAck::Input {
                timeout_ns: self.save_timeout_ns,
            };
        }
        config
    }
}

fn tick_period(params: &Params) -> Result<Duration, ParamsError> {
    rate_param("control_hz", params.control_hz, 1000.0)
}

/// Seconds as ns, for a duration param: finite, ≥ 0 and under an hour.
fn ns(field: &str, seconds: f64) -> Result<u64, ParamsError> {
    let hour = Duration::ZERO..Duration::from_secs(3600);
    let ns = seconds_param(field, seconds, hour)?.as_nanos();
    Ok(u64::try_from(ns).unwrap_or(u64::MAX))
}

/// Every rule on the params; the settings they give when all hold.
pub(super) fn settings(params: &Params) -> Result<Settings, ParamsError> {
    if !(params.override_threshold > 0.0 && params.override_threshold < 1.0) {
        return Err(ParamsError::invalid(
            "override_threshold",
            format!("must be in (0, 1), got {}", params.override_threshold),
        ));
    }
    for (i, v) in params.max_velocity_m_s.iter().enumerate() {
        if !(v.is_finite() && *v >= 0.0 && *v <= 100.0) {
            return Err(ParamsError::invalid(
                &format!("max_velocity_m_s[{i}]"),
                format!("must be m/s in [0, 100], got {v}"),
            ));
        }
    }
    if !(params.max_yaw_rate_deg_s.is_finite()
        && (0.0..=3600.0).contains(&params.max_yaw_rate_deg_s))
    {
        return Err(ParamsError::invalid(
            "max_yaw_rate_deg_s",
            format!(
                "must be °/s in [0, 3600], got {}",
                params.max_yaw_rate_deg_s
            ),
        ));
    }
    let human_timeout_ns = ns("human_timeout_s", params.human_timeout_s)?;
    if human_timeout_ns == 0 {
        return Err(ParamsError::invalid(
            "human_timeout_s",
            "must be positive".into(),
        ));
    }
    // Both checked whichever applies, so a bad one is reported before it would matter.
    let save_delay_ns = ns("save_delay_s", params.save_delay_s)?;
    let save_timeout_ns = ns("save_timeout_s", params.save_timeout_s)?;
    let machine = Config {
        episode_kind: params.episode_kind,
        human_timeout_ns,
        policy_timeout_ns: ns("policy_timeout_s", params.policy_timeout_s)?,
        vehicle_timeout_ns: ns("vehicle_timeout_s", params.vehicle_timeout_s)?,
        override_threshold: params.override_threshold,
        failsafe_land_after_ns: ns("failsafe_land_s", params.failsafe_land_s)?,
        link_recover_ns: ns("link_recover_s", params.link_recover_s)?,
        end_hold_ns: ns("end_hold_s", params.end_hold_s)?,
        auto_start_after_ns: params
            .auto_start_s
            .map(|s| ns("auto_start_s", s))
            .transpose()?,
        restart_after_ns: ns("restart_after_s", params.restart_after_s)?,
        // The wiring's to say (`Settings::machine`).
        task_confirms: false,
        save_ack: SaveAck::Delay(save_delay_ns),
        limits: Limits {
            max_velocity_m_s: params.max_velocity_m_s,
            max_yaw_rate_rad_s: params.max_yaw_rate_deg_s.to_radians(),
        },
        first_episode: params.first_episode,
    };
    Ok(Settings {
        machine,
        save_timeout_ns,
        tick_period: tick_period(params)?,
        human_max_age: Duration::from_nanos(human_timeout_ns),
    })
}

/// The machine's config from the params and the wiring's part (for the shell's tests).
#[cfg(test)]
pub(super) fn config(params: &Params, wired: Wired) -> Result<Config, ParamsError> {
    settings(params).map(|s| s.machine(wired))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spoils one param.
    type Spoil = fn(&mut Params);

    #[test]
    fn every_range_rule_names_its_param() {
        let check = |params: &Params| settings(params).map(drop);
        check(&Params::default()).unwrap();
        let bad: [(Spoil, &str); 10] = [
            (|p| p.control_hz = 0.0, "control_hz"),
            (|p| p.control_hz = f64::NAN, "control_hz"),
            (|p| p.human_timeout_s = 0.0, "human_timeout_s"),
            (|p| p.policy_timeout_s = 1e20, "policy_timeout_s"),
            (|p| p.override_threshold = f32::NAN, "override_threshold"),
            (
                |p| p.max_velocity_m_s[2] = f64::INFINITY,
                "max_velocity_m_s[2]",
            ),
            (|p| p.max_yaw_rate_deg_s = -1.0, "max_yaw_rate_deg_s"),
            (|p| p.auto_start_s = Some(-1.0), "auto_start_s"),
            (|p| p.save_delay_s = f64::NAN, "save_delay_s"),
            (|p| p.save_timeout_s = -1.0, "save_timeout_s"),
        ];
        for (spoil, path) in bad {
            let mut params = Params::default();
            spoil(&mut params);
            let error = check(&params).unwrap_err();
            assert_eq!(error.path(), path, "{error}");
        }
    }
}
