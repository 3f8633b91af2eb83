//! `task`: the Go-To-Target task (thesis §5.2.3). It judges the episodes the arbiter starts —
//! watching the tag features and the vehicle state — and ends each one: success when the tag's
//! area in the image crosses a threshold, failure on collision, timeout, or the tag lost for too
//! long. It publishes the outcome as `TaskStatus`, which the arbiter ends the episode on.
//! Messages the judge cannot use (a stamp from the future, an area that is no fraction) are
//! dropped and counted ([`Absurd`]).

mod judge;

use std::time::Duration;

use hitl_schemas::{EpisodeEvent, Features, Header, TaskOutcome, TaskStatus, VehicleState};
use hitl_sdk::{
    rate_param, seconds_param, In, Node, NodeError, Operator, Out, ParamsError, PortSpec, Rejects,
};
use schemars::JsonSchema;
use serde::Deserialize;

pub use judge::{area_of, Absurd, Judge, Rules, Verdict, STAMP_SLACK_NS};

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Success once the tag covers this fraction of the image (0..1].
    pub success_area: f32,
    /// Failure after this many seconds without success (under a day).
    pub timeout_s: f64,
    /// Failure when the tag is out of sight this long (seconds, under a day).
    pub lost_timeout_s: f64,
    /// Running status updates per second, in (0, 1000].
    pub status_hz: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            success_area: 0.08,
            timeout_s: 20.0,
            lost_timeout_s: 2.0,
            status_hz: 5.0,
        }
    }
}

pub struct Task;

/// The judge's rules and the status period, from the checked params.
pub struct Config {
    rules: Rules,
    status_period: Duration,
}

const EPISODE: In<EpisodeEvent> = In::every("episode");
const FEATURES: In<Features> = In::every("features");
const STATE: In<VehicleState> = In::latest("state");
const STATUS: Out<TaskStatus> = Out::new("status");

enum Event {
    Episode(EpisodeEvent),
    State(VehicleState),
    Features(Features),
    Status,
}

impl Operator for Task {
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Follows;
    const KIND: &'static str = "task";
    const SUMMARY: &'static str =
        "judges go-to-tag episodes the arbiter starts: success on tag area, failure on collision, timeout, lost tag";
    type Params = Params;
    type Config = Config;

    fn inputs() -> Vec<PortSpec> {
        vec![EPISODE.spec(), FEATURES.spec(), STATE.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![STATUS.spec()]
    }

    fn configure(params: Params, _base: &std::path::Path) -> Result<Config, ParamsError> {
        Ok(Config {
            rules: rules(&params)?,
            status_period: status_period(&params)?,
        })
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        let mut judge = Judge::new(config.rules);
        let mut events = node.events::<Event>();
        events.on(EPISODE, Event::Episode)?;
        events.on(STATE, Event::State)?;
        events.on(FEATURES, Event::Features)?;
        events.timer(config.status_period, || Event::Status)?;
        let mut status_out = node.output_for(STATUS)?;
        let mut rejects = Rejects::default();
        while let Some(event) = events.next() {
            let now = event.received_ns;
            let verdict = match event.value {
                Event::Episode(e) => judge.on_episode(&e, now),
                Event::State(state) => judge.on_state(&state, now).unwrap_or_else(|absurd| {
                    rejects.reject(STATE.name(), absurd);
                    None
                }),
                Event::Features(f) => judge.on_features(&f, now).unwrap_or_else(|absurd| {
                    rejects.reject(FEATURES.name(), absurd);
                    None
                }),
                Event::Status => match judge.on_time(now) {
                    Some(verdict) => Some(verdict),
                    None => {
                        if let Some((id, started_ns)) = judge.running() {
                            status_out.send(TaskStatus {
                                header: Header::default(),
                                episode_id: id,
                                outcome: TaskOutcome::Running,
                                elapsed_s: now.saturating_sub(started_ns) as f64 / 1e9,
                                detail: String::new(),
                            })?;
                        }
                        None
                    }
                },
            };
            if let Some(Verdict {
                id,
                outcome,
                elapsed_s,
                detail,
            }) = verdict
            {
                tracing::info!(
                    "episode {id}: {} after {elapsed_s:.1} s: {detail}",
                    outcome.name()
                );
                status_out.send(TaskStatus {
                    header: Header::default(),
                    episode_id: id,
                    outcome,
                    elapsed_s,
                    detail,
                })?;
            }
        }
        if let Some(summary) = rejects.summary() {
            tracing::warn!("{summary}");
        }
        Ok(())
    }
}

fn status_period(params: &Params) -> Result<Duration, ParamsError> {
    rate_param("status_hz", params.status_hz, 1000.0)
}

fn rules(params: &Params) -> Result<Rules, ParamsError> {
    let seconds = |field: &str, value: f64| -> Result<u64, ParamsError> {
        let day = Duration::ZERO..Duration::from_secs(86_400);
        let ns = seconds_param(field, value, day)?.as_nanos();
        Ok(u64::try_from(ns).unwrap_or(u64::MAX))
    };
    if !(params.success_area > 0.0 && params.success_area <= 1.0) {
        return Err(ParamsError::invalid(
            "success_area",
            format!(
                "must be a fraction of the image in (0, 1], got {}",
                params.success_area
            ),
        ));
    }
    Ok(Rules {
        success_area: params.success_area,
        timeout_ns: seconds("timeout_s", params.timeout_s)?,
        lost_ns: seconds("lost_timeout_s", params.lost_timeout_s)?,
    })
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    #[test]
    fn every_range_rule_names_its_param() {
        let check = |params: Params| Task::configure(params, Path::new(".")).map(drop);
        check(Params::default()).unwrap();
        let bad = [
            (
                Params {
                    success_area: 0.0,
                    ..Params::default()
                },
                "success_area",
            ),
            (
                Params {
                    success_area: f32::NAN,
                    ..Params::default()
                },
                "success_area",
            ),
            (
                Params {
                    success_area: 1.5,
                    ..Params::default()
                },
                "success_area",
            ),
            (
                Params {
                    timeout_s: -1.0,
                    ..Params::default()
                },
                "timeout_s",
            ),
            (
                Params {
                    timeout_s: 1e300,
                    ..Params::default()
                },
                "timeout_s",
            ),
            (
                Params {
                    lost_timeout_s: f64::NAN,
                    ..Params::default()
                },
                "lost_timeout_s",
            ),
            (
                Params {
                    status_hz: 0.0,
                    ..Params::default()
                },
                "status_hz",
            ),
            (
                Params {
                    status_hz: f64::INFINITY,
                    ..Params::default()
                },
                "status_hz",
            ),
        ];
        for (params, path) in bad {
            let error = check(params).unwrap_err();
            assert_eq!(error.path(), path, "{error}");
        }
    }
}
