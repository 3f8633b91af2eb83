#![allow(clippy::unwrap_used, clippy::expect_used, reason = "tests")]
//! The rendered tag is where the camera model says it is: the real AprilTag detector, run on
//! frames the sim renders from start poses of both spawn sets and from points along the way to
//! the tag, finds corners that match the corners projected from ground truth. Here rather than
//! in the sim's crate: it needs the apriltag operator, and operators may not depend on each other.

#[path = "rendered/mod.rs"]
mod rendered;

use std::path::Path;

use hitl_op_apriltag::{Extractor, Params as DetectorParams};
use hitl_op_sim::{spawn, Camera, CameraParams, ImageParams, Lighting, Scene, SpawnSet, World};
use nalgebra::Vector3;
use rand::SeedableRng;

fn world() -> World {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/worlds/goto-tag.yaml"
    );
    World::load(Path::new(path)).unwrap()
}

/// Poses: every 5th start of each set, and the same starts moved 40 % and 70 % of the way
/// towards the tag.
fn poses(world: &World) -> Vec<(Vector3<f64>, f64)> {
    let mut poses = Vec::new();
    for set in [SpawnSet::Train, SpawnSet::Eval] {
        for episode in 0..20 {
            let start = spawn::start(world, &CameraParams::default(), set, 3, episode);
            for fraction in [0.0, 0.4, 0.7] {
                let mut p = start.position + (world.tag_center() - start.position) * fraction;
                p.z = start.position.z;
                poses.push((p, start.yaw));
            }
        }
    }
    poses
}

#[test]
fn detected_corners_match_the_projected_ground_truth() {
    let world = world();
    let scene = Scene::new(&world);
    let mut extractor = Extractor::new(&DetectorParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let (mut errors, mut missed, mut frames) = (Vec::new(), 0, 0);
    for (position, yaw) in poses(&world) {
        let (camera, detections) =
            rendered::detect(&mut extractor, &scene, position, yaw, &mut rng, frames);
        frames += 1;
        let Some(tag) = detections.detections.first() else {
            missed += 1;
            continue;
        };
        assert_eq!(tag.id, world.target.id);
        for (detected, truth) in tag.corners_px.iter().zip(world.tag_corners()) {
            let truth = camera.project(&truth).unwrap();
            errors.push(((detected[0] - truth.x).powi(2) + (detected[1] - truth.y).powi(2)).sqrt());
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let worst = errors[errors.len() - 1];
    eprintln!(
        "{frames} frames, {missed} without a detection; corner error median {median:.3} px, worst {worst:.3} px"
    );
    assert_eq!(missed, 0, "the tag is in view in every one of these frames");
    assert!(median < 1.0, "median corner error {median:.3} px");
    assert!(worst < 3.0, "worst corner error {worst:.3} px");
}

#[test]
fn lighting_blur_and_noise_do_not_hide_the_tag() {
    let world = world();
    let scene = Scene::new(&world);
    let mut extractor = Extractor::new(&DetectorParams::default()).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let start = spawn::start(&world, &CameraParams::default(), SpawnSet::Eval, 0, 0);
    let camera = Camera::posed(&CameraParams::default(), start.position, start.yaw);
    let rough = ImageParams {
        blur_px: 1.2,
        noise: 6.0,
        light_variation: 0.0,
    };
    for lighting in [
        Lighting {
            level: 0.7,
            gradient: 0.12,
        },
        Lighting {
            level: 1.25,
            gradient: -0.12,
        },
    ] {
        let image = rendered::frame(&scene, &camera, lighting, &rough, &mut rng, 0);
        let (detections, features) = extractor.extract(&image).unwrap();
        assert_eq!(detections.detections.len(), 1, "{lighting:?}");
        assert!(features.valid);
    }
}
