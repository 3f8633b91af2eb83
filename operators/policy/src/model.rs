//! A loaded, checked and warmed model. Loading refuses, with the reason, anything that would
//! misbehave on the inference path: bytes that are not ONNX, a model that breaks the contract,
//! or one that answers a probe input with NaN or infinity.

use std::time::Instant;

use ort::{session::Session, value::Tensor};
use sha2::{Digest, Sha256};

use crate::{contract::Contract, error::ModelError, onnxruntime};

/// Inferences run on each new model before it takes over, so its first real answer is not slow.
const WARMUP_RUNS: usize = 20;

pub struct Model {
    session: Session,
    /// First 12 hex digits of the model file's sha256.
    pub id: String,
    /// The graph's name, or where the model came from.
    pub name: String,
    pub source: String,
    pub loaded_at_ns: u64,
    /// The file itself, published with every take-over so what flew is recorded.
    pub bytes: hitl_schemas::Blob,
    input_shape: Vec<i64>,
    output_len: usize,
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model")
            .field("id", &self.id)
            .field("source", &self.source)
            .finish()
    }
}

/// The sha256 prefix that names a model everywhere (actions, info, logs).
pub fn model_id(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().take(6).map(|b| format!("{b:02x}")).collect()
}

impl Model {
    /// Loads `bytes` as an ONNX model, checks it against `contract`, probes and warms it.
    pub fn load(bytes: &[u8], contract: &Contract, source: &str) -> Result<Model, ModelError> {
        let environment = onnxruntime::environment()?;
        let session = |e: ort::Error| ModelError::Session(e);
        let mut builder = Session::builder(environment).map_err(session)?;
        // One thread: the model is tiny and the flow's other operators need the cores.
        builder = builder
            .with_intra_threads(1)
            .map_err(|e| session(e.into()))?;
        let session = builder
            .commit_from_memory(bytes)
            .map_err(|source| ModelError::NotOnnx {
                len: bytes.len(),
                source,
            })?;
        contract.check(&session)?;
        let name = session
            .metadata()
            .ok()
            .and_then(|m| m.name())
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| source.to_owned());
        let mut model = Model {
            session,
            id: model_id(bytes),
            name,
            source: source.to_owned(),
            loaded_at_ns: hitl_sdk::now_ns(),
            bytes: bytes.into(),
            input_shape: contract.input_shape(),
            output_len: contract.output_len(),
        };
        let n = contract.input_len();
        let probes: [Vec<f32>; 3] = [
            vec![0.0; n],
            (0..n)
                .map(|i| if i % 2 == 0 { 0.25 } else { 0.75 })
                .collect(),
            vec![1.0; n],
        ];
        for probe in &probes {
            let out = model.infer(probe)?;
            if let Some(&value) = out.iter().find(|v| !v.is_finite()) {
                return Err(ModelError::NotFinite {
                    value,
                    probe: probe.clone(),
                });
            }
        }
        for _ in 0..WARMUP_RUNS {
            model.infer(&probes[1])?;
        }
        Ok(model)
    }

    /// One inference. The output may hold NaN or infinity for some input (the probes only
    /// prove it finite for three): [`crate::respond`] refuses those.
    pub fn infer(&mut self, input: &[f32]) -> Result<Vec<f32>, ModelError> {
        let tensor = Tensor::from_array((self.input_shape.clone(), input.to_vec()))
            .map_err(ModelError::InputTensor)?;
        let outputs = self
            .session
            .run(ort::inputs![tensor])
            .map_err(ModelError::Inference)?;
        // Exactly one output: the contract checked it on load.
        let (_, values) = outputs[0]
            .try_extract_tensor::<f32>()
            .map_err(ModelError::NotFloat)?;
        if values.len() != self.output_len {
            return Err(ModelError::OutputLen {
                got: values.len(),
                want: self.output_len,
            });
        }
        Ok(values.to_vec())
    }

    /// One inference, timed.
    pub fn infer_timed(&mut self, input: &[f32]) -> (Result<Vec<f32>, ModelError>, u32) {
        // wall clock: how long inference takes, not flow time
        let started = Instant::now();
        let out = self.infer(input);
        let us = u32::try_from(started.elapsed().as_micros()).unwrap_or(u32::MAX);
        (out, us)
    }
}
