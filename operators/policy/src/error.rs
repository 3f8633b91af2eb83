//! The policy crate's errors: why the operator stops ([`PolicyError`]), why a model is refused
//! or an inference fails ([`ModelError`]), and how a model breaks the contract
//! ([`ContractError`]). Each keeps its source; the texts are what `policy load` answers and
//! the logs show.

use std::path::PathBuf;

use crate::onnxruntime::RuntimeError;

/// What stops the policy operator (returned through `NodeError::operator`).
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error("params.model: cannot read {path}: {source}")]
    ReadModel {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("params.model: {path}: {source}")]
    Model {
        path: PathBuf,
        #[source]
        source: ModelError,
    },
    #[error("cannot start the model loader thread: {0}")]
    LoaderThread(#[source] std::io::Error),
    #[error("the model loader thread panicked")]
    LoaderPanicked,
}

/// Why a model cannot be loaded, or one inference failed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error(transparent)]
    Runtime(#[from] RuntimeError),
    #[error("ONNX Runtime: {0}")]
    Session(#[source] ort::Error),
    #[error("not a loadable ONNX model ({len} bytes): {source}")]
    NotOnnx {
        len: usize,
        #[source]
        source: ort::Error,
    },
    #[error(transparent)]
    Contract(#[from] ContractError),
    #[error(
        "the model outputs {value} on the probe input {probe:?}; refusing a model that is not \
         finite"
    )]
    NotFinite { value: f32, probe: Vec<f32> },
    #[error("cannot build the input tensor: {0}")]
    InputTensor(#[source] ort::Error),
    #[error("inference failed: {0}")]
    Inference(#[source] ort::Error),
    #[error("the output is not float32: {0}")]
    NotFloat(#[source] ort::Error),
    #[error("the model answered {got} values; the contract wants {want}")]
    OutputLen { got: usize, want: usize },
}

/// How a loaded model differs from the declared contract: the first mismatch.
#[derive(Debug, thiserror::Error)]
pub enum ContractError {
    #[error("the model has {inputs} inputs and {outputs} outputs; the contract wants one of each")]
    Arity { inputs: usize, outputs: usize },
    #[error("the {role} is named '{name}'; the contract wants '{want}'")]
    Name {
        role: &'static str,
        name: String,
        want: String,
    },
    #[error("the {role} '{name}' is not a tensor")]
    NotTensor { role: &'static str, name: String },
    #[error("the {role} '{name}' holds {ty}; the contract wants float32")]
    ElementType {
        role: &'static str,
        name: String,
        ty: String,
    },
    #[error("the {role} '{name}' has shape {shape:?}; the contract wants {want:?}")]
    Shape {
        role: &'static str,
        name: String,
        shape: Vec<i64>,
        want: Vec<i64>,
    },
    #[error("the model was trained for {stated}, not the declared {declared}")]
    TrainedFor { stated: String, declared: String },
    #[error("the model's {key} metadata is not a contract: {source}")]
    Metadata {
        key: &'static str,
        #[source]
        source: serde_json::Error,
    },
}
