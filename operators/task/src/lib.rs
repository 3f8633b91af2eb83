//! `task`: the Go-To-Target task (thesis §5.2.3). It runs episodes — asks the vehicle to reset,
//! watches the tag features and the vehicle state — and ends each one: success when the tag's
//! area in the image crosses a threshold, failure on collision, timeout, or the tag lost for too
//! long. It publishes the outcome as `TaskStatus` and the episode's start and end as
//! `EpisodeEvent`.

mod judge;

use std::time::Duration;

use hitl_runtime::{now_ns, Node, NodeError, Operator, PortSpec};
use hitl_schemas::{
    EpisodeEvent, EpisodeEventKind, Features, Header, TaskOutcome, TaskStatus, VehicleState,
};
use schemars::JsonSchema;
use serde::Deserialize;

pub use judge::{area_of, Action, Judge, Rules};

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Success once the tag covers this fraction of the image (0..1).
    pub success_area: f32,
    /// Failure after this many seconds without success.
    pub timeout_s: f64,
    /// Failure when the tag is out of sight this long.
    pub lost_timeout_s: f64,
    /// Pause between episodes (seconds).
    pub reset_delay_s: f64,
    /// Stop after this many episodes (absent: run until the flow stops).
    pub episodes: Option<u64>,
    /// Id of the first episode.
    pub first_episode: u64,
    /// Running status updates per second.
    pub status_hz: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            success_area: 0.08,
            timeout_s: 20.0,
            lost_timeout_s: 2.0,
            reset_delay_s: 0.5,
            episodes: None,
            first_episode: 1,
            status_hz: 5.0,
        }
    }
}

pub struct Task;

impl Operator for Task {
    const KIND: &'static str = "task";
    const SUMMARY: &'static str =
        "runs and judges go-to-tag episodes: success on tag area, failure on collision, timeout, lost tag";
    type Params = Params;

    fn inputs() -> Vec<PortSpec> {
        vec![
            PortSpec::of::<Features>("features").every(),
            PortSpec::of::<VehicleState>("state"),
        ]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![
            PortSpec::of::<TaskStatus>("status"),
            PortSpec::of::<EpisodeEvent>("episode"),
        ]
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let rules = rules(&params)?;
        let mut features = node.input::<Features>("features")?;
        let mut states = node.input::<VehicleState>("state")?;
        let mut status_out = node.output::<TaskStatus>("status")?;
        let mut episode_out = node.output::<EpisodeEvent>("episode")?;
        // The vehicle must hear the first reset.
        if !episode_out.wait_for_subscribers(Duration::from_secs(10))? {
            tracing::warn!("nobody subscribes to the episode events yet; starting anyway");
        }
        // The vehicle publishing its state means it is up and listening: start then.
        while node.is_running() && states.recv_timeout(Duration::from_millis(100))?.is_none() {}
        let status_period = (1e9 / params.status_hz.max(0.1)) as u64;
        let mut judge = Judge::new(rules, params.first_episode, now_ns());
        let mut next_status = 0u64;
        let (mut done, mut successes) = (0u64, 0u64);
        while node.is_running() {
            let mut actions = Vec::new();
            if let Some(state) = states.recv_timeout(Duration::from_millis(5))? {
                actions.extend(judge.on_state(&state));
            }
            while let Some(f) = features.try_recv()? {
                actions.extend(judge.on_features(&f));
            }
            let now = now_ns();
            actions.extend(judge.on_time(now));
            for action in actions {
                match action {
                    Action::Start { id } => {
                        if params.episodes.is_some_and(|n| done >= n) {
                            tracing::info!("{done} episodes done, {successes} successful");
                            return Ok(());
                        }
                        episode_out.send(event(
                            id,
                            EpisodeEventKind::Started,
                            TaskOutcome::Running,
                        ))?;
                    }
                    Action::End {
                        id,
                        outcome,
                        elapsed_s,
                        detail,
                    } => {
                        done += 1;
                        successes += u64::from(outcome == TaskOutcome::Success);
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
                        episode_out.send(event(id, EpisodeEventKind::Ended, outcome))?;
                    }
                }
            }
            if let Some((id, started_ns)) = judge.running().filter(|_| now >= next_status) {
                next_status = now + status_period;
                status_out.send(TaskStatus {
                    header: Header::default(),
                    episode_id: id,
                    outcome: TaskOutcome::Running,
                    elapsed_s: now.saturating_sub(started_ns) as f64 / 1e9,
                    detail: String::new(),
                })?;
            }
        }
        Ok(())
    }
}

fn event(episode_id: u64, kind: EpisodeEventKind, outcome: TaskOutcome) -> EpisodeEvent {
    EpisodeEvent {
        header: Header::default(),
        episode_id,
        kind,
        outcome,
        ..EpisodeEvent::default()
    }
}

fn rules(params: &Params) -> Result<Rules, NodeError> {
    let seconds = |field: &str, value: f64| -> Result<u64, NodeError> {
        if value.is_finite() && value >= 0.0 {
            Ok((value * 1e9) as u64)
        } else {
            Err(NodeError::Failed(format!(
                "params.{field}: must be a number of seconds ≥ 0, got {value}"
            )))
        }
    };
    if !(params.success_area > 0.0 && params.success_area <= 1.0) {
        return Err(NodeError::Failed(format!(
            "params.success_area: must be a fraction of the image in (0, 1], got {}",
            params.success_area
        )));
    }
    Ok(Rules {
        success_area: params.success_area,
        timeout_ns: seconds("timeout_s", params.timeout_s)?,
        lost_ns: seconds("lost_timeout_s", params.lost_timeout_s)?,
        reset_delay_ns: seconds("reset_delay_s", params.reset_delay_s)?,
        restart_after_ns: 2_000_000_000,
    })
}
