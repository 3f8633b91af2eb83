//! A model's contract: the names, shapes and element types of its input and output. Checked on
//! every load, so a model trained for another feature vector or action is refused with the
//! exact mismatch rather than producing nonsense at run time.

use hitl_sdk::ParamsError;
use ort::{session::Session, value::ValueType};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::ContractError;

/// Most floats a tensor of the contract may hold: the policy's input and output are small
/// vectors, and a shape beyond this is a typo that would allocate without end.
pub const MAX_ELEMENTS: usize = 1 << 20;

/// One tensor the model takes or gives: float32, with this name and shape (`-1`: any size, fed
/// as 1).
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

    /// The rules `hitl-flow check` reports for `params.contract`: every dimension -1 or
    /// positive, and at most [`MAX_ELEMENTS`] floats per tensor.
    pub fn validate(&self) -> Result<(), ParamsError> {
        for (role, spec) in [("input", &self.input), ("output", &self.output)] {
            let invalid = |message: String| ParamsError::Invalid {
                path: format!("contract.{role}.shape"),
                message,
            };
            if let Some(bad) = spec.shape.iter().find(|&&d| d == 0 || d < -1) {
                return Err(invalid(format!(
                    "{:?}: a dimension is -1 (any) or positive, not {bad}",
                    spec.shape
                )));
            }
            let elements = spec.shape.iter().try_fold(1usize, |n, &d| {
                n.checked_mul(usize::try_from(d).unwrap_or(1))
                    .filter(|&n| n <= MAX_ELEMENTS)
            });
            if elements.is_none() {
                return Err(invalid(format!(
                    "{:?} holds more than {MAX_ELEMENTS} floats",
                    spec.shape
                )));
            }
        }
        Ok(())
    }

    /// Checks a loaded model against this contract; the error names the first mismatch.
    pub fn check(&self, session: &Session) -> Result<(), ContractError> {
        let (inputs, outputs) = (session.inputs(), session.outputs());
        let (Some(input), Some(output), 1, 1) =
            (inputs.first(), outputs.first(), inputs.len(), outputs.len())
        else {
            return Err(ContractError::Arity {
                inputs: inputs.len(),
                outputs: outputs.len(),
            });
        };
        compare("input", &self.input, input.name(), input.dtype())?;
        compare("output", &self.output, output.name(), output.dtype())?;
        if let Ok(metadata) = session.metadata() {
            if let Some(stated) = metadata.custom(METADATA_KEY) {
                let stated = serde_json::from_str::<Contract>(&stated).map_err(|source| {
                    ContractError::Metadata {
                        key: METADATA_KEY,
                        source,
                    }
                })?;
                if &stated != self {
                    return Err(ContractError::TrainedFor {
                        stated: stated.describe(),
                        declared: self.describe(),
                    });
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

fn compare(
    role: &'static str,
    want: &TensorSpec,
    name: &str,
    dtype: &ValueType,
) -> Result<(), ContractError> {
    if name != want.name {
        return Err(ContractError::Name {
            role,
            name: name.into(),
            want: want.name.clone(),
        });
    }
    let ValueType::Tensor { ty, shape, .. } = dtype else {
        return Err(ContractError::NotTensor {
            role,
            name: name.into(),
        });
    };
    if *ty != ort::value::TensorElementType::Float32 {
        return Err(ContractError::ElementType {
            role,
            name: name.into(),
            ty: format!("{ty:?}"),
        });
    }
    let shape: Vec<i64> = shape.iter().copied().collect();
    let fits = shape.len() == want.shape.len()
        && shape
            .iter()
            .zip(&want.shape)
            .all(|(&got, &wanted)| got == wanted || got < 0 || wanted < 0);
    if !fits {
        return Err(ContractError::Shape {
            role,
            name: name.into(),
            shape,
            want: want.shape.clone(),
        });
    }
    Ok(())
}

/// Floats in a tensor of `shape`, dynamic dimensions counting as 1; saturating, though a
/// validated contract never gets near it.
fn elements(shape: &[i64]) -> usize {
    shape
        .iter()
        .map(|&d| usize::try_from(d).unwrap_or(1).max(1))
        .fold(1usize, usize::saturating_mul)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with_input(shape: Vec<i64>) -> Contract {
        let mut contract = Contract::default();
        contract.input.shape = shape;
        contract
    }

    #[test]
    fn shapes_are_validated() {
        Contract::default().validate().unwrap();
        with_input(vec![-1, 8]).validate().unwrap();
        with_input(vec![1, 1 << 20]).validate().unwrap();
        for bad in [
            vec![1, 0],
            vec![-2, 8],
            vec![1 << 20, 2],
            vec![i64::MAX, i64::MAX],
        ] {
            let error = with_input(bad.clone()).validate().unwrap_err();
            assert_eq!(error.path(), "contract.input.shape", "{bad:?}: {error}");
        }
        let mut contract = Contract::default();
        contract.output.shape = vec![0];
        assert_eq!(
            contract.validate().unwrap_err().path(),
            "contract.output.shape"
        );
    }

    #[test]
    fn lengths_never_overflow() {
        assert_eq!(with_input(vec![-1, 8]).input_len(), 8);
        assert_eq!(with_input(vec![i64::MAX, i64::MAX]).input_len(), usize::MAX);
    }
}
