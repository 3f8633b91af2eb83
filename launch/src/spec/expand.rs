//! `"**"` as an input's source: one input per output of every other operator of the flow, named
//! `operator/output` — what a recorder is wired with. Expanded after parsing, once every
//! operator (and so every output) is known, and before validation, so each expanded input is
//! checked like one written out by hand.

use super::{model::*, validate::outputs_of};
use hitl_sdk::BuiltinKind;

/// The source that stands for every output of the flow.
pub const ALL_OUTPUTS: &str = "**";

pub(crate) fn expand_all_outputs(dataflow: &mut Dataflow, kinds: &[BuiltinKind]) {
    let outputs: Vec<(String, Vec<String>)> = dataflow
        .operators
        .iter()
        .map(|op| {
            let names = outputs_of(kinds, op)
                .unwrap_or_default()
                .into_iter()
                .map(|(name, _)| name)
                .collect();
            (op.id.clone(), names)
        })
        .collect();
    for op in &mut dataflow.operators {
        let Some(at) = op
            .inputs
            .iter()
            .position(|i| i.from_operator == ALL_OUTPUTS)
        else {
            continue;
        };
        let all = op.inputs.remove(at);
        // A second "**" adds nothing.
        op.inputs.retain(|i| i.from_operator != ALL_OUTPUTS);
        // Not its own outputs: an operator does not receive what it sends.
        for (producer, names) in outputs.iter().filter(|(id, _)| id != &op.id) {
            for output in names {
                let taken = op
                    .inputs
                    .iter()
                    .any(|i| &i.from_operator == producer && &i.from_output == output);
                if !taken {
                    op.inputs.push(InputSpec {
                        name: format!("{producer}/{output}"),
                        from_operator: producer.clone(),
                        from_output: output.clone(),
                        r#type: None,
                        ..all.clone()
                    });
                }
            }
        }
    }
}
