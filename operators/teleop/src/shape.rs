//! Stick shaping, the same for every device: dead zone, gain, and the guarantee that whatever a
//! device reports, a published axis is finite and within -1..1.

use hitl_schemas::HumanInput;

/// How raw deflections become published axes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaping {
    /// Deflections up to this fraction of full read as 0 (sticks do not centre exactly).
    pub dead_zone: f32,
    /// Full deflection publishes this fraction of the vehicle's maximum rate.
    pub gain: f32,
}

impl Default for Shaping {
    fn default() -> Self {
        Shaping {
            dead_zone: 0.1,
            gain: 1.0,
        }
    }
}

impl Shaping {
    /// A raw deflection (-1..1, anything else is tolerated) as a published axis: dead zone, then
    /// `sign`, then gain. Never NaN, never outside -1..1.
    pub fn axis(&self, raw: f32, sign: f32) -> f32 {
        finite_unit(dead_zone(raw, self.dead_zone) * sign * self.gain)
    }
}

/// Applies a dead zone of `dead_zone` (a fraction of full deflection in [0, 1)) to `value` and
/// rescales what is left so that the output grows continuously from 0 at the edge of the dead
/// zone to ±1 at full deflection. Non-finite input reads as 0 (centred); input beyond ±1 as ±1;
/// a dead zone outside [0, 1) (or NaN) as none.
pub fn dead_zone(value: f32, dead_zone: f32) -> f32 {
    if !value.is_finite() {
        return 0.0;
    }
    let value = value.clamp(-1.0, 1.0);
    let zone = if (0.0..1.0).contains(&dead_zone) {
        dead_zone
    } else {
        0.0
    };
    let magnitude = value.abs();
    if magnitude <= zone {
        0.0
    } else {
        value.signum() * (magnitude - zone) / (1.0 - zone)
    }
}

/// `value` clamped to -1..1, 0 if it is not a number.
pub fn finite_unit(value: f32) -> f32 {
    if value.is_finite() {
        value.clamp(-1.0, 1.0)
    } else {
        0.0
    }
}

/// Sticks centred, no buttons, deadman released: what a device that is gone publishes.
pub fn released() -> HumanInput {
    HumanInput {
        axes: vec![0.0; HumanInput::AXES.len()],
        buttons: vec![false; HumanInput::BUTTONS.len()],
        ..HumanInput::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn inside_the_dead_zone_is_zero() {
        assert_eq!(dead_zone(0.05, 0.1), 0.0);
        assert_eq!(dead_zone(-0.1, 0.1), 0.0);
        assert_eq!(dead_zone(0.0, 0.0), 0.0);
    }

    #[test]
    fn the_rest_is_rescaled_to_full_range() {
        assert_eq!(dead_zone(1.0, 0.1), 1.0);
        assert_eq!(dead_zone(-1.0, 0.1), -1.0);
        assert!((dead_zone(0.55, 0.1) - 0.5).abs() < 1e-6);
        assert!((dead_zone(-0.55, 0.1) + 0.5).abs() < 1e-6);
        // No dead zone: the identity.
        assert_eq!(dead_zone(0.3, 0.0), 0.3);
    }

    #[test]
    fn continuous_at_the_edge() {
        let just_outside = dead_zone(0.1 + 1e-4, 0.1);
        assert!(just_outside > 0.0 && just_outside < 1e-3, "{just_outside}");
    }

    #[test]
    fn garbage_reads_as_centred_or_full() {
        assert_eq!(dead_zone(f32::NAN, 0.1), 0.0);
        assert_eq!(dead_zone(f32::INFINITY, 0.1), 0.0);
        assert_eq!(dead_zone(3.0, 0.1), 1.0);
        assert_eq!(dead_zone(-3.0, 0.1), -1.0);
        // A bad dead zone is ignored rather than dividing by zero.
        assert_eq!(dead_zone(0.5, 1.0), 0.5);
        assert_eq!(dead_zone(0.5, f32::NAN), 0.5);
    }

    #[test]
    fn gain_and_sign_apply_after_the_dead_zone() {
        let shaping = Shaping {
            dead_zone: 0.2,
            gain: 0.5,
        };
        assert_eq!(shaping.axis(1.0, -1.0), -0.5);
        assert_eq!(shaping.axis(0.1, 1.0), 0.0);
        assert_eq!(shaping.axis(f32::NAN, 1.0), 0.0);
    }

    #[test]
    fn released_has_every_axis_and_button() {
        let input = released();
        assert_eq!(input.axes.len(), 4);
        assert_eq!(input.buttons.len(), 2);
        assert!(!input.deadman && !input.estop);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(10_000))]

        #[test]
        fn shaped_axes_are_finite_and_in_range(
            raw in any::<f32>(),
            zone in any::<f32>(),
            gain in any::<f32>(),
            sign in any::<f32>(),
        ) {
            let shaped = Shaping { dead_zone: zone, gain }.axis(raw, sign);
            prop_assert!(shaped.is_finite() && (-1.0..=1.0).contains(&shaped), "{shaped}");
        }

        #[test]
        fn dead_zone_keeps_sign_and_is_monotonic(
            a in -1.0f32..=1.0,
            b in -1.0f32..=1.0,
            zone in 0.0f32..0.99,
        ) {
            let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
            prop_assert!(dead_zone(lo, zone) <= dead_zone(hi, zone));
            prop_assert!(dead_zone(a, zone) * a >= 0.0);
            prop_assert!(dead_zone(a, zone).abs() <= a.abs() + 1e-6);
        }
    }
}
