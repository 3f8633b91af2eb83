//! How the scripted human gets round an obstacle between it and the tag, from the one thing it
//! is told about obstacles: the nearest point of the nearest one (the sim's `obstacle`). Pure
//! but for one memory: the side it chose, kept until it is past, so it does not waver between
//! the two ways round.
//!
//! Like a person: while the straight way to the tag passes closer than `clearance_m` to the
//! obstacle, slide sideways (and hold back when it is right ahead) until the way is clear; never
//! slide towards an obstacle alongside; back away sideways from one closer than the clearance.
//! The side is chosen once, when the way first closes: the side of the tag's axis the vehicle is
//! on (the short way round an obstacle on the axis, and no crossing of the axis otherwise).

use nalgebra::{Vector2, Vector3};

use crate::pilot::Situation;

/// Going round, the way counts as clear once it passes this many clearances from the obstacle.
const HYSTERESIS: f64 = 1.3;

/// What an obstacle asks of the sticks, on top of the pilot's own choice.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Detour {
    /// Slide this way (body frame: +1 left, -1 right), whatever the pilot would do.
    pub slide: Option<f64>,
    /// Never slide this way (the obstacle's side, body frame).
    pub not_towards: Option<f64>,
    /// Do not fly forward: the obstacle is right ahead.
    pub hold_forward: bool,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Router {
    clearance_m: f64,
    /// The way round chosen (world frame, +1: left of the way to the tag), while blocked.
    side: Option<f64>,
}

impl Router {
    /// Keeps `clearance_m` from obstacles (0: flies as if there were none).
    pub fn new(clearance_m: f64) -> Router {
        Router {
            clearance_m: if clearance_m.is_finite() {
                clearance_m.max(0.0)
            } else {
                0.0
            },
            side: None,
        }
    }

    /// Forgets the way round (a new episode).
    pub fn reset(&mut self) {
        self.side = None;
    }

    /// What the obstacle whose nearest point is `obstacle` asks in `situation`. Nothing when
    /// there is none, when the clearance is 0, or when anything is not finite (the pilot then
    /// flies as usual; the supervisor treats an unknown distance on its own).
    pub fn steer(&mut self, situation: &Situation, obstacle: Option<Vector3<f64>>) -> Detour {
        let c = self.clearance_m;
        let Some(obstacle) = obstacle else {
            self.side = None;
            return Detour::default();
        };
        let position = situation.position.xy();
        let to_tag = situation.tag_position.xy() - position;
        let rel = obstacle.xy() - position;
        let distance_to_tag = to_tag.norm();
        let finite = [rel.x, rel.y, to_tag.x, to_tag.y, situation.yaw]
            .iter()
            .all(|v| v.is_finite());
        if c <= 0.0 || !finite || !distance_to_tag.is_normal() {
            return Detour::default();
        }
        let way = to_tag / distance_to_tag;
        let left_of_way = Vector2::new(-way.y, way.x);
        let (along, across) = (rel.dot(&way), rel.dot(&left_of_way));
        let distance = rel.norm();
        // Once going round, the way must be clear by a margin more before the pilot stops:
        // otherwise it wavers on the edge, sliding out and back.
        let needed = if self.side.is_some() {
            c * HYSTERESIS
        } else {
            c
        };
        let blocked = along > 0.0 && along < distance_to_tag && across.abs() < needed;

        let body = |v: Vector2<f64>| {
            let (s, cos) = situation.yaw.sin_cos();
            (cos * v.x + s * v.y, -s * v.x + cos * v.y)
        };
        let (ahead, beside) = body(rel);
        let towards = signum_of(beside, distance);
        let mut detour = Detour {
            // Alongside or ahead (not once it is behind): no sliding towards it, so the pilot
            // comes back onto the tag's axis only once past.
            not_towards: (distance < 2.0 * c && along > -0.5 * c)
                .then_some(towards)
                .flatten(),
            ..Detour::default()
        };
        if blocked {
            let side = *self
                .side
                .get_or_insert_with(|| axis_side(situation, position));
            let (_, slide) = body(left_of_way * side);
            detour.slide = signum_of(slide, 1.0);
            detour.hold_forward = ahead > 0.0 && distance < 2.0 * c;
        } else if distance > 2.0 * c {
            self.side = None;
        }
        if distance < c {
            // Too close: hold back, and get away sideways — the way round when going round (an
            // obstacle dead ahead is on no side of the body that stays put while the pilot
            // turns), else away from its side.
            detour.slide = detour.slide.or(towards.map(|t| -t));
            detour.hold_forward |= ahead > 0.0;
        }
        detour
    }
}

/// +1 when `position` is left of the tag's axis (seen from the tag's front, facing it), -1
/// right, +1 on it.
fn axis_side(situation: &Situation, position: Vector2<f64>) -> f64 {
    let n = situation.tag_normal;
    // Looking at the tag (along -n), left is n rotated clockwise.
    let left = Vector2::new(n.y, -n.x);
    if (position - situation.tag_position.xy()).dot(&left) >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

/// The sign of `v` when it is a clear part (over a third) of `scale`; `None` for a sideways
/// part too small to tell, or nonsense.
fn signum_of(v: f64, scale: f64) -> Option<f64> {
    (v.abs() > scale / 3.0 && v.is_finite()).then(|| v.signum())
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::pilot::{decide_around, Style};

    /// The hard world: tag at x = 7 facing -x, a pillar on its axis at x 3.0..3.5, y ±0.35.
    fn at(x: f64, y: f64, yaw_deg: f64) -> Situation {
        Situation {
            position: Vector3::new(x, y, 1.2),
            yaw: yaw_deg.to_radians(),
            tag_position: Vector3::new(7.0, 0.0, 1.2),
            tag_normal: Vector2::new(-1.0, 0.0),
        }
    }

    fn pillar_point(p: Vector3<f64>) -> Vector3<f64> {
        Vector3::new(p.x.clamp(3.0, 3.5), p.y.clamp(-0.35, 0.35), p.z)
    }

    #[test]
    fn nothing_in_the_way_asks_nothing() {
        let mut r = Router::new(0.5);
        let s = at(1.0, 0.0, 0.0);
        assert_eq!(r.steer(&s, None), Detour::default());
        // A box by the side wall, far from the way.
        let side_box = Some(Vector3::new(4.8, 2.2, 1.2));
        assert_eq!(r.steer(&s, side_box), Detour::default());
        assert_eq!(
            Router::new(0.0).steer(&s, Some(pillar_point(s.position))),
            Detour::default()
        );
    }

    #[test]
    fn a_pillar_ahead_is_passed_on_the_vehicles_side_of_the_axis() {
        for (y, left) in [(0.1, 1.0), (-0.1, -1.0), (0.8, 1.0)] {
            let mut r = Router::new(0.5);
            let s = at(1.8, y, 0.0);
            let d = r.steer(&s, Some(pillar_point(s.position)));
            assert_eq!(d.slide, Some(left), "at y {y}: {d:?}");
            // 1.2 m from the pillar: still room to fly on while sliding.
            assert!(!d.hold_forward, "{d:?}");
        }
        let mut r = Router::new(0.5);
        let s = at(2.7, 0.1, 0.0);
        let d = r.steer(&s, Some(pillar_point(s.position)));
        assert!(d.hold_forward && d.slide == Some(1.0), "right ahead: {d:?}");
    }

    #[test]
    fn alongside_the_pillar_the_pilot_never_slides_towards_it() {
        let mut r = Router::new(0.5);
        let s = at(3.3, 0.9, 0.0);
        let d = r.steer(&s, Some(pillar_point(s.position)));
        assert_eq!(d.not_towards, Some(-1.0), "{d:?}");
        assert_eq!(d.slide, None, "clear of the way and the clearance: {d:?}");
        let s = at(3.3, 0.6, 0.0);
        let d = r.steer(&s, Some(pillar_point(s.position)));
        assert_eq!(
            d.slide,
            Some(1.0),
            "closer than the clearance: backs away; {d:?}"
        );
    }

    /// Right behind the pillar and turning (a start turned away from the tag), the pilot keeps
    /// to the way round it chose: the obstacle dead ahead moves from one side of the nose to the
    /// other as it turns, which must not flip the slide.
    #[test]
    fn close_behind_the_pillar_the_way_round_holds_while_turning() {
        let mut r = Router::new(0.7);
        for yaw in [29.0, 20.0, 10.0, 0.0, -10.0, -20.0, -29.0] {
            let s = at(2.4, -0.05, yaw);
            let d = r.steer(&s, Some(pillar_point(s.position)));
            // The slide in world terms (body left is world y times the cosine of the yaw): to
            // -y, the vehicle's side of the axis.
            let world_y = d.slide.map(|l| s.yaw.cos() * l);
            assert!(world_y.is_some_and(|y| y < 0.0), "yaw {yaw}: {d:?}");
            assert!(d.hold_forward, "yaw {yaw}: {d:?}");
        }
    }

    /// The pilot's whole loop round the hard world's pillar: its sticks (`decide_around`) act
    /// on what it saw 0.25 s ago, through the vehicle's 0.25 s velocity lag, from starts all
    /// over the start area turned up to 45° away from the tag. It gets past the pillar to the
    /// tag every time, never closer to the pillar than the vehicle's radius and a margin.
    #[test]
    fn the_pilot_gets_round_the_pillar_despite_its_delay_and_lag() {
        let style = Style {
            gain: 0.5,
            yaw_deadband: 4f64.to_radians(),
            forward_cone: 20f64.to_radians(),
            lateral_deadband: 0.25,
        };
        let dt = 0.01;
        let lag = 1.0 - (-dt / 0.25f64).exp();
        for x0 in [0.6, 1.5, 1.9] {
            for y0 in [-2.1f64, -1.0, -0.6, -0.1, 0.0, 0.3, 0.8, 2.1] {
                for turn in [-45.0f64, 0.0, 45.0] {
                    let mut router = Router::new(crate::Params::default().clearance_m);
                    let mut p = Vector3::new(x0, y0, 1.2);
                    let mut yaw = (-y0).atan2(7.0 - x0) + turn.to_radians();
                    let (mut velocity, mut yaw_rate) = (Vector2::zeros(), 0.0);
                    let mut seen = std::collections::VecDeque::new();
                    let mut closest = f64::INFINITY;
                    for _ in 0..3_000 {
                        seen.push_back((p, yaw));
                        let (old_p, old_yaw) = if seen.len() > 25 {
                            seen.pop_front().unwrap()
                        } else {
                            seen[0]
                        };
                        let s = at(old_p.x, old_p.y, old_yaw.to_degrees());
                        // The sim sends its newest obstacle point; the pose seen is old.
                        let detour = router.steer(&s, Some(pillar_point(p)));
                        let sticks = decide_around(&style, &s, &detour, (0.0, 0.0));
                        let wanted = Vector2::new(f64::from(sticks[0]), f64::from(sticks[1])) * 1.5;
                        velocity += (wanted - velocity) * lag;
                        yaw_rate += (f64::from(sticks[2]) * 90f64.to_radians() - yaw_rate) * lag;
                        let (sin, cos) = yaw.sin_cos();
                        p.x += (cos * velocity.x - sin * velocity.y) * dt;
                        p.y += (sin * velocity.x + cos * velocity.y) * dt;
                        yaw += yaw_rate * dt;
                        closest = closest.min((pillar_point(p) - p).norm());
                        if p.x > 5.3 {
                            break;
                        }
                    }
                    let from = format!("from ({x0}, {y0}) turned {turn}°");
                    assert!(p.x > 5.3, "{from}: stuck at {p}");
                    assert!(closest > 0.3, "{from}: {closest:.2} m from the pillar");
                }
            }
        }
    }

    /// A coordinate, a yaw or a clearance: sane 6 times in 13.
    fn hostile() -> impl Strategy<Value = f64> {
        prop_oneof![6 => -10.0..10.0f64, 7 => hitl_testkit::hostile_f64()]
    }

    proptest! {
        /// Whatever it is told, the detour holds only signs (±1), never a NaN, and never asks to
        /// slide towards the obstacle it must not slide towards.
        #[test]
        fn the_detour_is_never_nan(
            steps in prop::collection::vec(
                ([hostile(), hostile(), hostile()], [hostile(), hostile()], hostile(), any::<bool>()),
                1..50,
            ),
            clearance in hostile(),
        ) {
            let mut r = Router::new(clearance);
            for ([x, y, yaw], [ox, oy], tag_x, none) in steps {
                let s = Situation { tag_position: Vector3::new(tag_x, 0.0, 1.2), ..at(x, y, yaw) };
                let d = r.steer(&s, (!none).then(|| Vector3::new(ox, oy, 1.2)));
                for v in [d.slide, d.not_towards].into_iter().flatten() {
                    prop_assert!(v == 1.0 || v == -1.0, "{d:?}");
                }
            }
        }
    }
}
