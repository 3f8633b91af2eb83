//! Every built-in operator kind, to validate the shipped flows the benchmarks run exactly as
//! `hitl-flow check` and `up` do (params, and the outputs a `"**"` input expands to). The same
//! list as `hitl-flow`'s (cli/src/builtins.rs) with all its default features on; a kind missing
//! here makes a flow that uses it fail to load with "unknown kind", never measure wrongly.

use hitl_sdk::BuiltinKind;

pub fn all() -> Vec<BuiltinKind> {
    vec![
        hitl_sdk::builtin::<hitl_op_ticker::Ticker>(),
        hitl_sdk::builtin::<hitl_op_relay::Relay>(),
        hitl_sdk::builtin::<hitl_op_sink::Sink>(),
        hitl_sdk::builtin::<hitl_op_apriltag::AprilTag>(),
        hitl_sdk::builtin::<hitl_op_sim::Sim>(),
        hitl_sdk::builtin::<hitl_op_task::Task>(),
        hitl_sdk::builtin::<hitl_op_expert::Expert>(),
        hitl_sdk::builtin::<hitl_op_policy::Policy>(),
        hitl_sdk::builtin::<hitl_op_arbiter::ArbiterOperator>(),
        hitl_sdk::builtin::<hitl_op_teleop::Teleop>(),
        hitl_sdk::builtin::<hitl_op_recorder::Recorder>(),
        hitl_sdk::builtin::<hitl_op_player::Player>(),
        hitl_sdk::builtin::<hitl_op_gaze_filter::GazeFilter>(),
        hitl_sdk::builtin::<hitl_op_anafi::Anafi>(),
        // Not a default kind of `hitl-flow`, but `hitl-bench camera` measures it (with a
        // hitl-flow built with `--features camera`).
        hitl_sdk::builtin::<hitl_op_camera::Camera>(),
    ]
}
