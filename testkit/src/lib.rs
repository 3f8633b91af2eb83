//! What the operators' property tests share: the values a hostile peer, a broken sensor or a
//! hand-edited config can hand an operator ([`hostile`]), and the configuration their long
//! properties run under ([`proptest_config`]).
//!
//! Dev-only: operators, the SDK and the launcher take it as a dev-dependency, never as a
//! normal one (scripts/check-layers refuses that), so nothing here ships in an operator.

mod config;
pub mod hostile;

pub use config::{proptest_config, proptest_config_with_cases, CASES};
pub use hostile::{edge_u64, hostile_f32, hostile_f64};
