//! `player`: a recording replayed into a flow as the operator that recorded it — each declared
//! output `name: Type` publishes the recorded topic `/<from>/<name>` at its recorded pace
//! (times `speed`), stamps moved to now — so a detector or a policy can be re-run on what
//! really flew. Docs: docs/recording.md ("Replaying a recording").

mod params;
mod replay;
pub mod schedule;

use std::{
    path::{Path, PathBuf},
    time::Duration,
};

use hitl_sdk::{Node, NodeError, Operator, OutputsError, ParamsError, PortSpec};

pub use params::Params;

/// Why the player stopped.
#[derive(Debug, thiserror::Error)]
pub enum PlayerError {
    #[error(transparent)]
    Recording(#[from] hitl_recording::read::RecordingError),
    #[error("output '{output}' carries {type_name}, which the player cannot replay")]
    UnknownType { output: String, type_name: String },
    #[error(transparent)]
    Outputs(#[from] OutputsError),
}

pub struct Player;

/// What the player runs with: its params, checked, and the recording's files they select.
pub struct Config {
    files: Vec<PathBuf>,
    /// The recorded operator; `None`: the player's own id (known only when it runs).
    from: Option<String>,
    speed: f64,
    start: replay::Start,
}

impl Operator for Player {
    const KIND: &'static str = "player";
    const SUMMARY: &'static str =
        "replays a recording's topics as the outputs the YAML declares (`from:` the operator that recorded them)";
    const ANY_OUTPUTS: bool = true;
    type Params = Params;
    type Config = Config;

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn configure(params: Params, base: &Path) -> Result<Config, ParamsError> {
        params::check(&params)?;
        let start = replay::Start {
            wait: params::wait_for_subscribers(&params)?,
            // Checked: in [0, 60].
            lead_in: Duration::try_from_secs_f64(params.lead_in_s).unwrap_or_default(),
        };
        Ok(Config {
            files: files(&params, base)?,
            from: params.from,
            speed: params.speed,
            start,
        })
    }

    fn check_outputs(
        config: &Config,
        operator: &str,
        outputs: &[(String, String)],
    ) -> Result<(), OutputsError> {
        let from = config.from.as_deref().unwrap_or(operator);
        let topics = hitl_recording::read::topics(&config.files).map_err(recording_param)?;
        if outputs.is_empty() {
            return Err(ParamsError::Invalid {
                path: "recording".into(),
                message: format!(
                    "the player declares no outputs to replay; declare what it replays of '{from}', e.g. `outputs: {{ image: Image }}` (the recording has: {})",
                    hitl_recording::read::describe(&topics)
                ),
            }
            .into());
        }
        for (name, ty) in outputs {
            let topic = format!("/{from}/{name}");
            let message = match topics.get(&topic) {
                None => format!(
                    "the recording has no {topic} to replay; it has: {}",
                    hitl_recording::read::describe(&topics)
                ),
                Some(types) if types.len() == 1 && types.contains(ty) => continue,
                Some(types) => format!(
                    "declared {ty}, but the recording has {topic} as {}",
                    types.iter().cloned().collect::<Vec<_>>().join(" and ")
                ),
            };
            return Err(OutputsError::Output {
                output: name.clone(),
                message,
            });
        }
        Ok(())
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        let from = config.from.unwrap_or_else(|| node.name().to_owned());
        replay::run(&node, &config.files, &from, config.speed, config.start)
    }
}

/// The recording's files, relative paths against `base`; an error points at `recording`.
fn files(params: &Params, base: &Path) -> Result<Vec<PathBuf>, ParamsError> {
    hitl_recording::read::files(&base.join(&params.recording), params.episodes.as_deref())
        .map_err(recording_param)
}

fn recording_param(error: hitl_recording::read::RecordingError) -> ParamsError {
    let path = match &error {
        hitl_recording::read::RecordingError::Unusable { why, .. }
            if why.contains("`episodes`") || why.contains("no episode") =>
        {
            "episodes"
        }
        _ => "recording",
    };
    ParamsError::Invalid {
        path: path.into(),
        message: error.to_string(),
    }
}
