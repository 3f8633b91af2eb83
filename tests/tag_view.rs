#![allow(clippy::unwrap_used, clippy::expect_used, reason = "tests")]
//! The sim's `features` (the tag through the camera model, no pixels) against the real AprilTag
//! detector on the frames the sim renders: from 200 poses of both spawn sets, in the open room
//! and in the hard one (a pillar on the tag's axis, starts turned away), the camera model's
//! visibility rule and the detector agree on whether the tag is there, and the model's corner
//! noise matches the detector's corner error at the median. Here rather than in the sim's crate:
//! it needs the apriltag operator, and operators may not depend on each other.

#[path = "rendered/mod.rs"]
mod rendered;

use std::path::Path;

use hitl_op_apriltag::{Extractor, Params as DetectorParams};
use hitl_op_sim::{spawn, CameraParams, Scene, SpawnSet, TagView, TagViewParams, World};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn world(name: &str) -> World {
    let path = format!("{}/../configs/worlds/{name}", env!("CARGO_MANIFEST_DIR"));
    World::load(Path::new(&path)).unwrap()
}

/// 100 poses of a world: 25 starts of each set, and each moved 60 % of the way to the tag (at
/// the start's height and heading).
fn poses(world: &World) -> Vec<(Vector3<f64>, f64)> {
    let mut poses = Vec::new();
    for set in [SpawnSet::Train, SpawnSet::Eval] {
        for episode in 0..25 {
            let start = spawn::start(world, &CameraParams::default(), set, 11, episode);
            for fraction in [0.0, 0.6] {
                let mut p = start.position + (world.tag_center() - start.position) * fraction;
                p.z = start.position.z;
                poses.push((p, start.yaw));
            }
        }
    }
    poses
}

fn distance(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

#[test]
fn the_camera_model_sees_the_tag_where_the_detector_finds_it_with_its_corner_error() {
    let mut extractor = Extractor::new(&DetectorParams::default()).unwrap();
    let mut render_rng = ChaCha8Rng::seed_from_u64(5);
    let mut noise_rng = ChaCha8Rng::seed_from_u64(6);
    let (mut frames, mut agree, mut both_seen) = (0u64, 0u64, 0u64);
    let (mut detector_errors, mut model_errors) = (Vec::new(), Vec::new());
    let mut disagreements = Vec::new();
    for name in ["goto-tag.yaml", "goto-tag-hard.yaml"] {
        let world = world(name);
        let scene = Scene::new(&world);
        let view = TagView::new(&world, TagViewParams::default());
        for (position, yaw) in poses(&world) {
            let (camera, detections) = rendered::detect(
                &mut extractor,
                &scene,
                position,
                yaw,
                &mut render_rng,
                frames,
            );
            frames += 1;
            let found = detections
                .detections
                .iter()
                .find(|d| d.id == world.target.id);
            let modelled = view.visible_corners(&camera);
            if found.is_some() == modelled.is_some() {
                agree += 1;
            } else {
                disagreements.push(format!(
                    "{name} at ({:.2}, {:.2}) yaw {:.0}°: detector {}, model {}",
                    position.x,
                    position.y,
                    yaw.to_degrees(),
                    found.is_some(),
                    modelled.is_some()
                ));
            }
            let (Some(tag), Some(exact)) = (found, modelled) else {
                continue;
            };
            both_seen += 1;
            let noisy = view.observe(&camera, &mut noise_rng).unwrap();
            for i in 0..4 {
                detector_errors.push(distance(tag.corners_px[i], exact[i]));
                model_errors.push(distance(noisy[i], exact[i]));
            }
        }
    }
    let (detector, model) = (median(detector_errors), median(model_errors));
    let share = agree as f64 / frames as f64;
    eprintln!(
        "{frames} frames: the model and the detector agree on {agree} ({:.1} %), both see the tag \
         in {both_seen}; corner error median: detector {detector:.3} px, model {model:.3} px; \
         disagreements: {disagreements:#?}",
        100.0 * share
    );
    assert_eq!(frames, 200);
    // Both kinds of frames are there: the rule is tested, not only one answer of it.
    assert!(
        both_seen >= 40 && frames - both_seen >= 40,
        "{both_seen} of {frames} seen"
    );
    assert!(
        share >= 0.98,
        "agree on {:.1} %: {disagreements:#?}",
        100.0 * share
    );
    assert!(
        (detector - model).abs() <= 0.05,
        "corner error median: detector {detector:.3} px, model {model:.3} px"
    );
}
