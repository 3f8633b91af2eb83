//! `player`: a recording replayed into a flow as the operator that recorded it — each declared
//! output `name: Type` publishes the recorded topic `/<from>/<name>` at its recorded pace
//! (times `speed`), stamps moved to now — so a detector or a policy can be re-run on what
//! really flew. Docs: docs/recording.md ("Replaying a recording").

mod params;
mod replay;
pub mod schedule;

use std::{path::Path, time::Duration};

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

impl Operator for Player {
    const KIND: &'static str = "player";
    const SUMMARY: &'static str =
        "replays a recording's topics as the outputs the YAML declares (`from:` the operator that recorded them)";
    const ANY_OUTPUTS: bool = true;
    type Params = Params;

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn check(params: &Params, base: &Path) -> Result<(), ParamsError> {
        params::check(params)?;
        files(params, base).map(drop)
    }

    fn check_outputs(
        params: &Params,
        base: &Path,
        operator: &str,
        outputs: &[(String, String)],
    ) -> Result<(), OutputsError> {
        let from = params.from.as_deref().unwrap_or(operator);
        let topics =
            hitl_recording::read::topics(&files(params, base)?).map_err(recording_param)?;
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

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let files = files(&params, Path::new(".")).map_err(NodeError::from)?;
        let from = params
            .from
            .clone()
            .unwrap_or_else(|| node.name().to_owned());
        // Checked: in [0, 60].
        let lead_in = Duration::try_from_secs_f64(params.lead_in_s).unwrap_or_default();
        let start = replay::Start {
            wait: params::wait_for_subscribers(&params)?,
            lead_in,
        };
        replay::run(&node, &files, &from, params.speed, start)
    }
}

/// The recording's files, relative paths against `base`; an error points at `recording`.
fn files(params: &Params, base: &Path) -> Result<Vec<std::path::PathBuf>, ParamsError> {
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
