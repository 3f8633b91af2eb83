//! From a feature vector to the action sent, pure: the model is a function passed in, so the
//! whole decision — what the contract lets into the model, what comes out — is tested without
//! ONNX Runtime.
//!
//! A feature vector is a peer's message and a model's output is only proven finite on the
//! probes it passed at load: either may be garbage. What cannot be answered is not answered
//! ([`Unanswered`], counted by the operator), rather than sent as a made-up "hold still" that
//! would keep a broken policy looking alive to the arbiter — which, hearing nothing, lets the
//! human or the failsafe fly. No action leaves with a NaN or an infinity in it.

use hitl_schemas::Features;

use crate::{error::ModelError, postprocess::unit_speed};

/// Why a feature vector got no action.
#[derive(Debug, thiserror::Error)]
pub enum Unanswered {
    #[error("{len} values; the model needs {need}")]
    TooShort { len: usize, need: usize },
    #[error("values[{index}] is {value}")]
    NotFinite { index: usize, value: f32 },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error("the model answered {got} values; the contract wants {want}")]
    OutputLen { got: usize, want: usize },
    #[error("the model answered {value} at action[{index}]")]
    OutputNotFinite { index: usize, value: f32 },
}

/// The shapes the contract gives, and the post-processing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answering {
    /// The model reads the first `input_len` values (a detector may send more: apriltag
    /// appends the tag's area).
    pub input_len: usize,
    pub output_len: usize,
    /// See [`unit_speed`].
    pub unit_speed: Option<f32>,
}

/// The action for `features`, asking `model` only when the tag is in view and the values the
/// contract feeds it are all there and finite. No tag in view: hold still (zeros), without
/// asking. The action has `output_len` finite values.
pub fn respond(
    features: &Features,
    answering: Answering,
    model: impl FnOnce(&[f32]) -> Result<Vec<f32>, ModelError>,
) -> Result<Vec<f32>, Unanswered> {
    if !features.valid {
        // The policy cannot see its target, so it holds still.
        return Ok(vec![0.0; answering.output_len]);
    }
    let need = answering.input_len;
    let input = features.values.get(..need).ok_or(Unanswered::TooShort {
        len: features.values.len(),
        need,
    })?;
    if let Some((index, &value)) = input.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Unanswered::NotFinite { index, value });
    }
    let raw = model(input)?;
    if raw.len() != answering.output_len {
        return Err(Unanswered::OutputLen {
            got: raw.len(),
            want: answering.output_len,
        });
    }
    if let Some((index, &value)) = raw.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(Unanswered::OutputNotFinite { index, value });
    }
    Ok(unit_speed(&raw, answering.unit_speed))
}

#[cfg(test)]
mod tests;
