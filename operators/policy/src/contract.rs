//! A model's contract: the names, shapes and element types of its input and output. Checked on
//! every load, so a model trained for another feature vector or action is refused with the
//! exact mismatch rather than producing nonsense at run time.

use ort::{session::Session, value::ValueType};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One tensor the model takes or gives: float32, with this name and shape (`-1`: any size).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TensorSpec {
    pub name: String,
    pub shape: Vec<i64>,
}

#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Contract {
    pub input: TensorSpec,
    pub output: TensorSpec,
}

/// Where a model states the contract it was trained for (JSON), in its ONNX metadata.
pub const METADATA_KEY: &str = "hitl.contract";

impl Default for Contract {
    /// The thesis's policy: 8 tag-corner coordinates in, (forward, left, yaw) out (§5.2.6).
    fn default() -> Self {
        Contract {
            input: TensorSpec {
                name: "features".into(),
                shape: vec![1, 8],
            },
            output: TensorSpec {
                name: "action".into(),
                shape: vec![1, 3],
            },
        }
    }
}

impl Contract {
    /// Number of floats in the input (dynamic dimensions count as 1).
    pub fn input_len(&self) -> usize {
        elements(&self.input.shape)
    }

    pub fn output_len(&self) -> usize {
        elements(&self.output.shape)
    }

    /// The input shape with dynamic dimensions set to 1, as fed at run time.
    pub fn input_shape(&self) -> Vec<i64> {
        self.input
            .shape
            .iter()
            .map(|&d| if d < 0 { 1 } else { d })
            .collect()
    }

    /// Checks a loaded model against this contract; the error names the first mismatch.
    pub fn check(&self, session: &Session) -> Result<(), String> {
        let (inputs, outputs) = (session.inputs(), session.outputs());
        if inputs.len() != 1 || outputs.len() != 1 {
            return Err(format!(
                "the model has {} inputs and {} outputs; the contract wants one of each",
                inputs.len(),
                outputs.len()
            ));
        }
        compare("input", &self.input, inputs[0].name(), inputs[0].dtype())?;
        compare(
            "output",
            &self.output,
            outputs[0].name(),
            outputs[0].dtype(),
        )?;
        if let Ok(metadata) = session.metadata() {
            if let Some(stated) = metadata.custom(METADATA_KEY) {
                match serde_json::from_str::<Contract>(&stated) {
                    Ok(stated) if &stated == self => {}
                    Ok(stated) => {
                        return Err(format!(
                            "the model was trained for {}, not the declared {}",
                            stated.describe(),
                            self.describe()
                        ))
                    }
                    Err(e) => {
                        return Err(format!(
                            "the model's {METADATA_KEY} metadata is not a contract: {e}"
                        ))
                    }
                }
            }
        }
        Ok(())
    }

    pub fn describe(&self) -> String {
        format!(
            "{}{:?} → {}{:?}",
            self.input.name, self.input.shape, self.output.name, self.output.shape
        )
    }
}

fn compare(role: &str, want: &TensorSpec, name: &str, dtype: &ValueType) -> Result<(), String> {
    if name != want.name {
        return Err(format!(
            "the {role} is named '{name}'; the contract wants '{}'",
            want.name
        ));
    }
    let ValueType::Tensor { ty, shape, .. } = dtype else {
        return Err(format!("the {role} '{name}' is not a tensor"));
    };
    if *ty != ort::value::TensorElementType::Float32 {
        return Err(format!(
            "the {role} '{name}' holds {ty:?}; the contract wants float32"
        ));
    }
    let shape: Vec<i64> = shape.iter().copied().collect();
    let fits = shape.len() == want.shape.len()
        && shape
            .iter()
            .zip(&want.shape)
            .all(|(&got, &wanted)| got == wanted || got < 0 || wanted < 0);
    if !fits {
        return Err(format!(
            "the {role} '{name}' has shape {shape:?}; the contract wants {:?}",
            want.shape
        ));
    }
    Ok(())
}

fn elements(shape: &[i64]) -> usize {
    shape
        .iter()
        .map(|&d| usize::try_from(d).unwrap_or(1).max(1))
        .product()
}
