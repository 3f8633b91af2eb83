//! `clock: sim`: what `check` requires of such a flow, and what `up` tells its operators
//! ([`hitl_sdk::flow_time::ClockWiring`]).

use std::collections::BTreeMap;

use hitl_sdk::{flow_time::ClockWiring, keys::intersects, BuiltinKind, ClockRole};

use super::{model::*, plan::PlannedOperator, validate::kind_of, Code, Diagnostic};

/// In a `clock: sim` flow: exactly one operator advances the time, every other runs on it, and
/// all run here (the barrier asks every operator at every step; across machines that is a
/// round trip per step).
pub(crate) fn check(dataflow: &Dataflow, kinds: &[BuiltinKind], errors: &mut Vec<Diagnostic>) {
    let (Clock::Sim, at) = dataflow.clock else {
        return;
    };
    let mut masters = Vec::new();
    for op in &dataflow.operators {
        let refuse = |why: String, hint: &str| {
            Diagnostic::new(Code::ClockUnsupported, op.loc, why).hint(hint.to_owned())
        };
        if op.machine.is_some() {
            errors.push(refuse(
                format!(
                    "operator '{}' is placed on a machine, and the flow runs on `clock: sim`",
                    op.id
                ),
                "flow time is for flows on one machine: drop `machine:`, or `clock: sim`",
            ));
        }
        match (&op.exec, kind_of(kinds, op).map(|k| k.clock)) {
            (Exec::Run(_), _) => errors.push(refuse(
                format!("operator '{}' runs a program (`run:`), which cannot follow `clock: sim`", op.id),
                "only built-in kinds run on flow time (`hitl-flow op --list`); drop `clock: sim` to run it on the wall clock",
            )),
            (_, Some(ClockRole::Master)) => masters.push(op.id.as_str()),
            (Exec::Builtin(kind), Some(ClockRole::WallOnly)) => errors.push(refuse(
                format!("operator '{}' ({kind}) needs the wall clock: it cannot run on `clock: sim`", op.id),
                "a device, a human at the controls or a recording played at its pace lives in wall time; drop it or `clock: sim`",
            )),
            // Unknown kinds are reported on their own.
            (_, Some(ClockRole::Follows) | None) => {}
        }
    }
    match masters.as_slice() {
        [_] => {}
        [] => errors.push(
            Diagnostic::new(
                Code::ClockUnsupported,
                at,
                "`clock: sim` but no operator advances the time",
            )
            .hint("add the simulator (`op: sim`): its steps are the flow's time"),
        ),
        several => errors.push(
            Diagnostic::new(
                Code::ClockUnsupported,
                at,
                format!(
                    "`clock: sim` with {} simulators ({}): one clock has one master",
                    several.len(),
                    several.join(", ")
                ),
            )
            .hint("keep one `op: sim` per `clock: sim` flow"),
        ),
    }
}

/// What every operator of a `clock: sim` flow finds in [`hitl_sdk::flow_time::ENV_VAR`];
/// `None` in wall time. `start_ns`: flow time at the start (the wall clock now).
pub(crate) fn wiring(
    dataflow: &Dataflow,
    kinds: &[BuiltinKind],
    planned: &[PlannedOperator],
    start_ns: u64,
) -> Option<ClockWiring> {
    if dataflow.clock.0 != Clock::Sim {
        return None;
    }
    let master = dataflow
        .operators
        .iter()
        .find(|op| kind_of(kinds, op).is_some_and(|k| k.clock == ClockRole::Master))?;
    let inputs: Vec<&str> = planned
        .iter()
        .flat_map(|p| p.wiring.inputs.values().map(|i| i.key.as_str()))
        .collect();
    let fanout: BTreeMap<String, u32> = planned
        .iter()
        .flat_map(|p| p.wiring.outputs.values().map(|o| o.key.clone()))
        .map(|key| {
            let n = inputs
                .iter()
                .filter(|input| intersects(&key, input))
                .count();
            (key, u32::try_from(n).unwrap_or(u32::MAX))
        })
        .collect();
    Some(ClockWiring {
        master: master.id.clone(),
        start_ns,
        participants: dataflow.operators.iter().map(|op| op.id.clone()).collect(),
        fanout,
    })
}

#[cfg(test)]
mod tests {
    use hitl_sdk::keys::intersects;

    #[test]
    fn a_recorder_on_everything_counts_once_per_data_key() {
        assert!(intersects("hitl/f/sim/state", "hitl/f/**"));
        assert!(intersects("hitl/f/sim/state", "hitl/f/sim/state"));
        assert!(!intersects("hitl/f/sim/state", "hitl/f/sim/pose"));
        assert!(!intersects(&hitl_sdk::keys::flow_time("f"), "hitl/f/**"));
    }
}
