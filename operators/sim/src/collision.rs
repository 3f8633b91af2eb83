//! Collisions of the vehicle (a sphere) with the tag's wall, the obstacles and the arena's edge.
//! Touching the floor counts too, unless the vehicle is landing.

use nalgebra::Vector3;

use crate::world::World;

/// What the vehicle hit, if anything.
pub fn collision(world: &World, position: &Vector3<f64>, landing: bool) -> Option<String> {
    let r = world.vehicle.radius_m;
    let to_wall = (world.tag_center() - position).dot(&-world.tag_normal());
    if to_wall < r {
        return Some("the tag's wall".into());
    }
    for (i, o) in world.obstacles.iter().enumerate() {
        let nearest = Vector3::new(
            position.x.clamp(o.min_m[0], o.max_m[0]),
            position.y.clamp(o.min_m[1], o.max_m[1]),
            position.z.clamp(o.min_m[2], o.max_m[2]),
        );
        if (nearest - position).norm() < r {
            return Some(format!("obstacle {i}"));
        }
    }
    let a = &world.arena;
    let outside = [(position.x, a.x_m), (position.y, a.y_m)]
        .iter()
        .any(|(v, [lo, hi])| *v - r < *lo || *v + r > *hi)
        || position.z + r > a.z_m[1];
    if outside {
        return Some("the arena's edge".into());
    }
    if position.z <= a.z_m[0] + 0.02 && !landing {
        return Some("the floor".into());
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> World {
        crate::world::shipped_world()
    }

    #[test]
    fn open_space_is_clear_and_walls_are_not() {
        let w = world();
        assert_eq!(collision(&w, &Vector3::new(2.0, 0.0, 1.2), false), None);
        assert!(collision(&w, &Vector3::new(5.9, 0.0, 1.2), false)
            .unwrap()
            .contains("wall"));
        assert!(collision(&w, &Vector3::new(3.5, 2.5, 1.0), false)
            .unwrap()
            .contains("obstacle"));
        assert!(collision(&w, &Vector3::new(2.0, -2.95, 1.0), false)
            .unwrap()
            .contains("edge"));
        assert!(collision(&w, &Vector3::new(2.0, 0.0, 0.0), false)
            .unwrap()
            .contains("floor"));
        assert_eq!(collision(&w, &Vector3::new(2.0, 0.0, 0.0), true), None);
    }

    #[test]
    fn every_start_is_clear() {
        use crate::spawn::{start, SpawnSet};
        for w in [world(), crate::world::hard_world()] {
            for episode in 0..500 {
                for set in [SpawnSet::Train, SpawnSet::Eval] {
                    let s = start(&w, &hitl_pinhole::CameraParams::default(), set, 1, episode);
                    assert_eq!(collision(&w, &s.position, false), None, "{s:?}");
                }
            }
        }
    }
}
