//! Values that break careless arithmetic, as a peer, a sensor or a config may send them.
//!
//! Each float strategy draws only the dangerous values, so a test mixes in its own ordinary
//! range at the weight it needs — how often a case must be sane to reach the deep paths is the
//! test's business, not the kit's:
//!
//! ```
//! use proptest::prelude::*;
//! use hitl_testkit::hostile_f64;
//!
//! // A velocity: ordinary 6 times in 16, else NaN, ±inf, 1e300, a subnormal, -0.0 …
//! let velocity = prop_oneof![6 => -3.0..3.0f64, 10 => hostile_f64()];
//! # let _ = velocity;
//! ```
//!
//! The ordinary range goes first: proptest shrinks a `prop_oneof!` towards its first arm, so a
//! failure is reported with as many ordinary values as it can keep.

use proptest::prelude::*;

/// NaN, both infinities, huge finite values (1e300, whose square overflows; `f64::MAX` and
/// `f64::MIN`), subnormals of both signs and the smallest one, both zeros, and now and then
/// anything at all (`any::<f64>()`, every class of float).
pub fn hostile_f64() -> BoxedStrategy<f64> {
    prop_oneof![
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => Just(f64::MAX),
        1 => Just(f64::MIN),
        1 => Just(f64::MIN_POSITIVE / 4.0),
        1 => Just(-f64::MIN_POSITIVE / 4.0),
        1 => Just(f64::from_bits(1)),
        1 => Just(-0.0),
        1 => Just(0.0),
        2 => any::<f64>(),
    ]
    .boxed()
}

/// [`hostile_f64`]'s values for `f32`: NaN, ±inf, ±1e30 (its square overflows), `f32::MAX`
/// and `f32::MIN`, subnormals of both signs and the smallest one, both zeros, and anything.
pub fn hostile_f32() -> BoxedStrategy<f32> {
    prop_oneof![
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(1e30),
        1 => Just(-1e30),
        1 => Just(f32::MAX),
        1 => Just(f32::MIN),
        1 => Just(f32::MIN_POSITIVE / 4.0),
        1 => Just(-f32::MIN_POSITIVE / 4.0),
        1 => Just(f32::from_bits(1)),
        1 => Just(-0.0),
        1 => Just(0.0),
        2 => any::<f32>(),
    ]
    .boxed()
}

/// Sequence numbers, stamps and ids at the ends of their range (0, `u64::MAX - 1`,
/// `u64::MAX`: a `+ 1` or a subtraction there overflows) as often as anything else.
pub fn edge_u64() -> BoxedStrategy<u64> {
    prop_oneof![Just(0), Just(u64::MAX), Just(u64::MAX - 1), any::<u64>()].boxed()
}

#[cfg(test)]
mod tests {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;

    use super::*;

    /// Every dangerous class turns up in a few thousand draws, so no property that uses these
    /// silently loses one.
    #[test]
    fn every_kind_of_hostile_float_is_drawn() {
        let mut runner = TestRunner::deterministic();
        let values: Vec<f64> = (0..5_000)
            .map(|_| hostile_f64().new_tree(&mut runner).unwrap().current())
            .collect();
        type Kind = (&'static str, fn(f64) -> bool);
        let kinds: [Kind; 8] = [
            ("NaN", f64::is_nan),
            ("+inf", |v| v == f64::INFINITY),
            ("-inf", |v| v == f64::NEG_INFINITY),
            ("huge", |v| v.is_finite() && v.abs() >= 1e300),
            ("subnormal", |v| v.is_subnormal()),
            ("negative subnormal", |v| v.is_subnormal() && v < 0.0),
            ("-0.0", |v| v == 0.0 && v.is_sign_negative()),
            ("+0.0", |v| v == 0.0 && v.is_sign_positive()),
        ];
        for (name, is) in kinds {
            assert!(values.iter().any(|&v| is(v)), "no {name} in 5000 draws");
        }
        let floats: Vec<f32> = (0..5_000)
            .map(|_| hostile_f32().new_tree(&mut runner).unwrap().current())
            .collect();
        assert!(floats.iter().any(|v| v.is_nan()));
        assert!(floats.iter().any(|v| v.is_subnormal()));
        assert!(floats.iter().any(|v| v.is_infinite() && *v < 0.0));
        assert!(floats.iter().any(|v| v.is_finite() && v.abs() >= 1e30));
    }

    #[test]
    fn both_ends_of_u64_are_drawn() {
        let mut runner = TestRunner::deterministic();
        let values: Vec<u64> = (0..1_000)
            .map(|_| edge_u64().new_tree(&mut runner).unwrap().current())
            .collect();
        for edge in [0, u64::MAX - 1, u64::MAX] {
            assert!(values.contains(&edge), "{edge} never drawn");
        }
    }
}
