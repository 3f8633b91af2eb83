//! Episode start poses: drawn from the training or the evaluation set, which never overlap
//! (thesis §5.2.3), and reproducible: the same seed, set and episode give the same start.
//!
//! The spawn rectangle is cut into square cells coloured like a checkerboard; training starts
//! lie in the "even" cells, evaluation starts in the "odd" ones. Yaw faces the tag, give or take
//! the world's jitter, so the tag starts in view — unless the world turns starts away from it by
//! `yaw_offset_deg`, drawn after everything else so a world without it starts where it always
//! did. A world with `tag_in_view` keeps only starts from which the camera sees the tag.

use nalgebra::{Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use schemars::JsonSchema;
use serde::Deserialize;

use hitl_pinhole::{Camera, CameraParams};

use crate::{vehicle::wrap_angle, world::World, TagView, TagViewParams};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SpawnSet {
    /// Starts for collecting demonstrations and training.
    Train,
    /// Starts for measuring a policy; disjoint from `train`.
    Eval,
}

impl SpawnSet {
    pub fn name(self) -> &'static str {
        match self {
            SpawnSet::Train => "train",
            SpawnSet::Eval => "eval",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Start {
    pub position: Vector3<f64>,
    pub yaw: f64,
}

/// The cell `(i, j)` a horizontal position falls in, if inside the spawn rectangle.
pub fn cell_of(world: &World, position: Vector2<f64>) -> Option<(usize, usize)> {
    let s = &world.spawn;
    let (i, j) = (
        (position.x - s.x_m[0]) / s.cell_m,
        (position.y - s.y_m[0]) / s.cell_m,
    );
    let (nx, ny) = grid(world);
    (i >= 0.0 && j >= 0.0 && (i as usize) < nx && (j as usize) < ny)
        .then_some((i as usize, j as usize))
}

/// Which set a cell belongs to.
pub fn set_of_cell((i, j): (usize, usize)) -> SpawnSet {
    if (i + j) % 2 == 0 {
        SpawnSet::Train
    } else {
        SpawnSet::Eval
    }
}

fn grid(world: &World) -> (usize, usize) {
    let s = &world.spawn;
    (
        ((s.x_m[1] - s.x_m[0]) / s.cell_m).floor().max(1.0) as usize,
        ((s.y_m[1] - s.y_m[0]) / s.cell_m).floor().max(1.0) as usize,
    )
}

/// The cells of one set.
pub fn cells(world: &World, set: SpawnSet) -> Vec<(usize, usize)> {
    let (nx, ny) = grid(world);
    (0..nx)
        .flat_map(|i| (0..ny).map(move |j| (i, j)))
        .filter(|&c| set_of_cell(c) == set)
        .collect()
}

/// Draws a world with `spawn.tag_in_view` makes before giving up on a start that shows the tag
/// (the sim's check refuses a world whose first starts need that many).
pub const MAX_DRAWS: usize = 1_000;

/// The start of episode `episode` in `set`, for `seed`. With `spawn.tag_in_view`, starts are
/// drawn again from the same stream until the tag is in view of `camera` by the camera model's
/// rule (every corner 4 px inside the frame, no part hidden: [`TagView`]); after
/// [`MAX_DRAWS`] the last draw is the start.
pub fn start(
    world: &World,
    camera: &CameraParams,
    set: SpawnSet,
    seed: u64,
    episode: u64,
) -> Start {
    let stream = match set {
        SpawnSet::Train => 0x7261_696e,
        SpawnSet::Eval => 0x6576_616c,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ stream);
    rng.set_stream(episode);
    let options = cells(world, set);
    let first = draw(world, &options, &mut rng);
    if !world.spawn.tag_in_view {
        return first;
    }
    let view = TagView::new(world, TagViewParams::default());
    let mut start = first;
    for _ in 1..MAX_DRAWS {
        if shows_tag(&view, camera, &start) {
            break;
        }
        start = draw(world, &options, &mut rng);
    }
    start
}

/// Whether `camera` at `start` sees the tag by `view`'s rule (the one `tag_in_view` keeps).
pub fn shows_tag(view: &TagView, camera: &CameraParams, start: &Start) -> bool {
    let posed = Camera::posed(camera, start.position, start.yaw);
    view.visible_corners(&posed).is_some()
}

/// One draw: a cell of the set, a point inside it, the heading to the tag with jitter and the
/// world's offset.
fn draw(world: &World, options: &[(usize, usize)], rng: &mut ChaCha8Rng) -> Start {
    let s = &world.spawn;
    let (i, j) = options
        .get(rng.random_range(0..options.len().max(1)))
        .copied()
        .unwrap_or((0, 0));
    // Keep a small margin inside the cell so rounding never moves a start across a border.
    let margin = s.cell_m * 0.05;
    let x = s.x_m[0] + (i as f64) * s.cell_m + rng.random_range(margin..s.cell_m - margin);
    let y = s.y_m[0] + (j as f64) * s.cell_m + rng.random_range(margin..s.cell_m - margin);
    let jitter = s.yaw_jitter_deg.to_radians();
    let offset = if jitter > 0.0 {
        rng.random_range(-jitter..=jitter)
    } else {
        0.0
    };
    let turned = match s.yaw_offset_deg {
        Some([lo, hi]) if hi > 0.0 => {
            let magnitude = if lo < hi {
                rng.random_range(lo..=hi)
            } else {
                lo
            };
            let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            side * magnitude.to_radians()
        }
        _ => 0.0,
    };
    let yaw = wrap_angle(world.bearing_to_tag(Vector2::new(x, y)) + offset + turned);
    Start {
        position: Vector3::new(x, y, s.z_m),
        yaw,
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn world() -> World {
        crate::world::shipped_world()
    }

    fn cam() -> CameraParams {
        CameraParams::default()
    }

    #[test]
    fn both_sets_have_cells_and_share_none() {
        let w = world();
        let (train, eval) = (cells(&w, SpawnSet::Train), cells(&w, SpawnSet::Eval));
        assert!(train.len() >= 4 && eval.len() >= 4);
        assert!(train.iter().all(|c| !eval.contains(c)));
    }

    #[test]
    fn the_same_seed_gives_the_same_starts() {
        let w = world();
        for episode in 0..20 {
            assert_eq!(
                start(&w, &cam(), SpawnSet::Eval, 7, episode),
                start(&w, &cam(), SpawnSet::Eval, 7, episode)
            );
        }
        assert_ne!(
            start(&w, &cam(), SpawnSet::Eval, 7, 1),
            start(&w, &cam(), SpawnSet::Eval, 8, 1)
        );
    }

    proptest! {
        #[test]
        fn starts_stay_in_their_set_and_face_the_tag(seed in any::<u64>(), episode in 0u64..10_000) {
            let w = world();
            for set in [SpawnSet::Train, SpawnSet::Eval] {
                let s = start(&w, &cam(), set, seed, episode);
                let cell = cell_of(&w, s.position.xy());
                prop_assert!(cell.is_some_and(|c| set_of_cell(c) == set), "{set:?} start {s:?} in {cell:?}");
                let off = wrap_angle(s.yaw - w.bearing_to_tag(s.position.xy()));
                prop_assert!(off.abs() <= w.spawn.yaw_jitter_deg.to_radians() + 1e-9);
            }
        }

        /// With `yaw_offset_deg`, every start is turned away from the tag by the offset, give
        /// or take the jitter, to either side.
        #[test]
        fn offset_starts_look_away_by_the_offset(
            seed in any::<u64>(), episode in 0u64..10_000, lo in 0.0..90.0f64, width in 0.0..60.0f64,
        ) {
            let mut w = world();
            w.spawn.yaw_offset_deg = Some([lo, lo + width]);
            let jitter = w.spawn.yaw_jitter_deg;
            let s = start(&w, &cam(), SpawnSet::Eval, seed, episode);
            let off = wrap_angle(s.yaw - w.bearing_to_tag(s.position.xy())).to_degrees().abs();
            prop_assert!(off >= lo - jitter - 1e-6 && off <= lo + width + jitter + 1e-6, "{off}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(10_000))]

        /// The pillar world: every start of both sets shows the whole tag to the sim's camera,
        /// stays in its set and clear of the obstacles.
        #[test]
        fn every_pillar_world_start_shows_the_tag(seed in any::<u64>(), episode in 0u64..100_000) {
            let w = crate::world::pillar_world();
            let view = TagView::new(&w, TagViewParams::default());
            for set in [SpawnSet::Train, SpawnSet::Eval] {
                let s = start(&w, &cam(), set, seed, episode);
                prop_assert!(shows_tag(&view, &cam(), &s), "{set:?} start {s:?}");
                let cell = cell_of(&w, s.position.xy());
                prop_assert!(cell.is_some_and(|c| set_of_cell(c) == set), "{s:?} in {cell:?}");
                prop_assert_eq!(crate::collision::collision(&w, &s.position, false), None);
            }
        }
    }

    #[test]
    fn the_pillar_world_turns_starts_both_ways_up_to_its_offset() {
        let w = crate::world::pillar_world();
        let (mut left, mut right, mut widest) = (0, 0, 0.0f64);
        for episode in 0..400 {
            let s = start(&w, &cam(), SpawnSet::Eval, 5, episode);
            let off = wrap_angle(s.yaw - w.bearing_to_tag(s.position.xy())).to_degrees();
            assert!(off.abs() <= 22.0 + w.spawn.yaw_jitter_deg + 1e-6, "{off}");
            widest = widest.max(off.abs());
            if off > 0.0 {
                left += 1;
            } else {
                right += 1;
            }
        }
        assert!(left > 100 && right > 100, "{left} left, {right} right");
        assert!(widest > 15.0, "the widest turn was {widest:.1}°");
    }

    #[test]
    fn an_offset_moves_no_start_and_turns_both_ways() {
        let plain = world();
        let mut turned = world();
        turned.spawn.yaw_offset_deg = Some([40.0, 50.0]);
        let (mut left, mut right) = (0, 0);
        for episode in 0..200 {
            let (a, b) = (
                start(&plain, &cam(), SpawnSet::Train, 3, episode),
                start(&turned, &cam(), SpawnSet::Train, 3, episode),
            );
            assert_eq!(a.position, b.position);
            if wrap_angle(b.yaw - a.yaw) > 0.0 {
                left += 1;
            } else {
                right += 1;
            }
        }
        assert!(left > 60 && right > 60, "{left} left, {right} right");
    }
}
