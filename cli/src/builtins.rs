//! The built-in operator kinds compiled into this binary, one cargo feature each.

use hitl_runtime::BuiltinKind;

pub fn all() -> Vec<BuiltinKind> {
    let mut kinds = Vec::new();
    #[cfg(feature = "ticker")]
    kinds.push(hitl_runtime::builtin::<hitl_op_ticker::Ticker>());
    #[cfg(feature = "relay")]
    kinds.push(hitl_runtime::builtin::<hitl_op_relay::Relay>());
    #[cfg(feature = "sink")]
    kinds.push(hitl_runtime::builtin::<hitl_op_sink::Sink>());
    kinds
}
