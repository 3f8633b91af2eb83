//! The built-in operator kinds compiled into this binary, one cargo feature each.

use hitl_sdk::BuiltinKind;

pub fn all() -> Vec<BuiltinKind> {
    [
        #[cfg(feature = "ticker")]
        hitl_sdk::builtin::<hitl_op_ticker::Ticker>(),
        #[cfg(feature = "relay")]
        hitl_sdk::builtin::<hitl_op_relay::Relay>(),
        #[cfg(feature = "sink")]
        hitl_sdk::builtin::<hitl_op_sink::Sink>(),
        #[cfg(feature = "apriltag")]
        hitl_sdk::builtin::<hitl_op_apriltag::AprilTag>(),
        #[cfg(feature = "sim")]
        hitl_sdk::builtin::<hitl_op_sim::Sim>(),
        #[cfg(feature = "task")]
        hitl_sdk::builtin::<hitl_op_task::Task>(),
        #[cfg(feature = "expert")]
        hitl_sdk::builtin::<hitl_op_expert::Expert>(),
        #[cfg(feature = "policy")]
        hitl_sdk::builtin::<hitl_op_policy::Policy>(),
        #[cfg(feature = "arbiter")]
        hitl_sdk::builtin::<hitl_op_arbiter::ArbiterOperator>(),
        #[cfg(feature = "teleop")]
        hitl_sdk::builtin::<hitl_op_teleop::Teleop>(),
        #[cfg(feature = "recorder")]
        hitl_sdk::builtin::<hitl_op_recorder::Recorder>(),
        #[cfg(feature = "player")]
        hitl_sdk::builtin::<hitl_op_player::Player>(),
        #[cfg(feature = "gaze_filter")]
        hitl_sdk::builtin::<hitl_op_gaze_filter::GazeFilter>(),
        #[cfg(feature = "mavlink")]
        hitl_sdk::builtin::<hitl_op_mavlink::Mavlink>(),
        #[cfg(feature = "camera")]
        hitl_sdk::builtin::<hitl_op_camera::Camera>(),
        #[cfg(feature = "anafi")]
        hitl_sdk::builtin::<hitl_op_anafi::Anafi>(),
    ]
    .into()
}
