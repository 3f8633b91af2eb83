//! The player's params and what `check` verifies of them before anything starts.

use std::path::PathBuf;

use hitl_sdk::{consumer_wait_param, ParamsError, DEFAULT_CONSUMER_WAIT_S};
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// A run directory (with its `manifest.json`) or one `.mcap` file, relative to the
    /// dataflow's directory.
    pub recording: PathBuf,
    /// The recorded operator whose outputs are replayed (`/<from>/<output>`); default: this
    /// operator's own id.
    #[serde(default)]
    pub from: Option<String>,
    /// Replay speed: 2.0 plays twice as fast. In (0, 100].
    #[serde(default = "one")]
    pub speed: f64,
    /// Only these episodes' files (ids as in the manifest); default: every file, in the
    /// manifest's order.
    #[serde(default)]
    pub episodes: Option<Vec<u64>>,
    /// Seconds to wait once every output has a subscriber, so that every consumer started with
    /// the flow is listening before the first message. In [0, 60].
    #[serde(default = "one")]
    pub lead_in_s: f64,
    /// Wait at most this long (seconds, under a day; default 10) for each output's first
    /// subscriber, then replay anyway.
    #[serde(default = "default_wait")]
    pub wait_for_subscribers_s: f64,
}

fn one() -> f64 {
    1.0
}

fn default_wait() -> f64 {
    DEFAULT_CONSUMER_WAIT_S
}

/// The start barrier's bound for each output.
pub fn wait_for_subscribers(params: &Params) -> Result<std::time::Duration, ParamsError> {
    consumer_wait_param("wait_for_subscribers_s", params.wait_for_subscribers_s)
}

/// The fastest replay allowed: beyond it the timing means nothing.
pub const MAX_SPEED: f64 = 100.0;

/// Checks the values the types cannot: speed and lead-in within range, episodes not empty.
pub fn check(params: &Params) -> Result<(), ParamsError> {
    if !(params.speed > 0.0 && params.speed <= MAX_SPEED) {
        return Err(ParamsError::Invalid {
            path: "speed".into(),
            message: format!("must be in (0, {MAX_SPEED}], got {}", params.speed),
        });
    }
    if !(0.0..=60.0).contains(&params.lead_in_s) {
        return Err(ParamsError::Invalid {
            path: "lead_in_s".into(),
            message: format!("must be seconds in [0, 60], got {}", params.lead_in_s),
        });
    }
    wait_for_subscribers(params)?;
    if params.episodes.as_ref().is_some_and(Vec::is_empty) {
        return Err(ParamsError::Invalid {
            path: "episodes".into(),
            message: "is empty: leave it out to replay every file".into(),
        });
    }
    if params
        .from
        .as_deref()
        .is_some_and(|f| f.is_empty() || f.contains('/'))
    {
        return Err(ParamsError::Invalid {
            path: "from".into(),
            message: "must be an operator id (as in `from: sim`)".into(),
        });
    }
    Ok(())
}
