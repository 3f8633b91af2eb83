//! How the scripted human decides, from ground truth, which way to push each stick. Pure.
//!
//! Like a person flying to a target: turn to face it, slide sideways to come at it square, fly
//! forward while it is roughly ahead. Each stick is pushed all-or-nothing and the result is
//! quantised as the thesis post-processes human data, `sgn(a) · GV` (§5.2.6).

use nalgebra::{Vector2, Vector3};

use crate::route::Detour;

/// Thresholds of the scripted pilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    /// Stick deflection when pushed (the thesis's gain value GV).
    pub gain: f32,
    /// Turn when the tag is more than this far off the nose (radians).
    pub yaw_deadband: f64,
    /// Fly forward only while the tag is within this angle of the nose (radians).
    pub forward_cone: f64,
    /// Slide sideways when more than this far off the tag's axis (metres).
    pub lateral_deadband: f64,
}

/// What the pilot sees: where it is, where it faces, and where the tag is and faces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Situation {
    pub position: Vector3<f64>,
    pub yaw: f64,
    pub tag_position: Vector3<f64>,
    /// The tag's outward normal, horizontal.
    pub tag_normal: Vector2<f64>,
}

/// Stick positions: forward, left, yaw (counter-clockwise), each in {-gain, 0, gain}.
pub type Sticks = [f32; 3];

/// The sticks a person would hold in `situation`. `noise` is added to the perceived bearing
/// (radians) and lateral offset (metres) before deciding, so choices near a threshold waver.
pub fn decide(style: &Style, situation: &Situation, noise: (f64, f64)) -> Sticks {
    decide_around(style, situation, &Detour::default(), noise)
}

/// [`decide`], with what an obstacle asks (`route`) overriding the forward and sideways sticks.
pub fn decide_around(
    style: &Style,
    situation: &Situation,
    detour: &Detour,
    noise: (f64, f64),
) -> Sticks {
    let to_tag = situation.tag_position.xy() - situation.position.xy();
    let bearing = bearing(situation) + noise.0;
    // Offset from the line through the tag along its normal, in the vehicle's body frame.
    let along = to_tag.dot(&situation.tag_normal);
    let foot = situation.tag_position.xy() - situation.tag_normal * along;
    let off_axis = foot - situation.position.xy();
    let (s, c) = situation.yaw.sin_cos();
    let lateral_body = -s * off_axis.x + c * off_axis.y + noise.1;

    let push = |condition: bool, sign: f64| {
        if condition {
            style.gain * sign.signum() as f32
        } else {
            0.0
        }
    };
    let lateral = match detour.slide {
        // A side that is no number is no detour.
        Some(side) if side.is_finite() => side,
        _ if lateral_body.abs() > style.lateral_deadband => lateral_body,
        _ => 0.0,
    };
    let towards_obstacle = detour
        .not_towards
        .is_some_and(|side| side.signum() == lateral.signum());
    [
        push(
            bearing.abs() < style.forward_cone && !detour.hold_forward,
            1.0,
        ),
        push(lateral != 0.0 && !towards_obstacle, lateral),
        push(bearing.abs() > style.yaw_deadband, bearing),
    ]
}

/// The tag's bearing off the vehicle's nose, radians in -π..π (counter-clockwise positive).
pub fn bearing(situation: &Situation) -> f64 {
    let to_tag = situation.tag_position.xy() - situation.position.xy();
    wrap(to_tag.y.atan2(to_tag.x) - situation.yaw)
}

fn wrap(angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    (angle + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    fn style() -> Style {
        Style {
            gain: 0.5,
            yaw_deadband: 4f64.to_radians(),
            forward_cone: 20f64.to_radians(),
            lateral_deadband: 0.25,
        }
    }

    fn at(x: f64, y: f64, yaw_deg: f64) -> Situation {
        Situation {
            position: Vector3::new(x, y, 1.2),
            yaw: yaw_deg.to_radians(),
            tag_position: Vector3::new(6.0, 0.0, 1.2),
            tag_normal: Vector2::new(-1.0, 0.0),
        }
    }

    #[test]
    fn straight_at_the_tag_means_forward_only() {
        assert_eq!(
            decide(&style(), &at(1.0, 0.0, 0.0), (0.0, 0.0)),
            [0.5, 0.0, 0.0]
        );
    }

    #[test]
    fn a_tag_to_the_left_turns_left_and_slides_onto_its_axis() {
        // Right of the tag's axis (y < 0), nose pointing right of it.
        let sticks = decide(&style(), &at(1.0, -1.0, -10.0), (0.0, 0.0));
        assert_eq!(sticks[2], 0.5, "turn counter-clockwise towards the tag");
        assert_eq!(sticks[1], 0.5, "slide left onto the axis");
        let sticks = decide(&style(), &at(1.0, 1.0, 60.0), (0.0, 0.0));
        assert_eq!(
            sticks,
            [0.0, -0.5, -0.5],
            "far off the nose: turn first, no forward"
        );
    }

    #[test]
    fn a_detour_overrides_forward_and_sideways_but_not_the_turn() {
        let s = at(2.0, 0.1, -10.0);
        let hold = Detour {
            slide: Some(1.0),
            hold_forward: true,
            ..Detour::default()
        };
        assert_eq!(
            decide_around(&style(), &s, &hold, (0.0, 0.0)),
            [0.0, 0.5, 0.5]
        );
        // Off the axis to the left, the pilot would slide right: not towards an obstacle there.
        let s = at(4.0, 0.8, 0.0);
        assert_eq!(decide(&style(), &s, (0.0, 0.0))[1], -0.5);
        let beside = Detour {
            not_towards: Some(-1.0),
            ..Detour::default()
        };
        assert_eq!(decide_around(&style(), &s, &beside, (0.0, 0.0))[1], 0.0);
    }

    proptest::proptest! {
        /// Any situation and detour (NaN and infinities too): every stick is 0 or ±gain.
        #[test]
        fn routed_sticks_are_always_quantised(
            x in proptest::num::f64::ANY, y in proptest::num::f64::ANY,
            yaw in proptest::num::f64::ANY, noise in proptest::num::f64::ANY,
            slide in proptest::option::of(proptest::num::f64::ANY),
            not_towards in proptest::option::of(proptest::num::f64::ANY),
            hold_forward in proptest::bool::ANY,
        ) {
            let detour = Detour { slide, not_towards, hold_forward };
            for stick in decide_around(&style(), &at(x, y, yaw), &detour, (noise, noise)) {
                proptest::prop_assert!([-0.5, 0.0, 0.5].contains(&stick), "{stick}");
            }
        }
    }

    #[test]
    fn sticks_are_quantised() {
        for x in [0.0, 1.0, 2.5] {
            for y in [-1.5, -0.2, 0.3, 1.4] {
                for yaw in [-30.0, -3.0, 0.0, 12.0] {
                    for stick in decide(&style(), &at(x, y, yaw), (0.01, -0.02)) {
                        assert!([-0.5, 0.0, 0.5].contains(&stick));
                    }
                }
            }
        }
    }
}
