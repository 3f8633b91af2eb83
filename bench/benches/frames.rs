//! The sim's camera: frames rendered per second, and — on those same frames — the apriltag
//! operator's time per frame against the C library's `apriltag_detector_detect` called directly.
//!
//! `cargo bench -p hitl-bench --bench frames` (docs/benchmarks.md). Here, not in the sim's crate:
//! it runs two operators together, and an operator may not depend on another.

#![allow(
    clippy::unwrap_used,
    reason = "a benchmark: a failure is a crash with its message"
)]

use std::{
    path::Path,
    time::{Duration, Instant},
};

use hitl_op_apriltag::{anchor::CDetector, Extractor, Params};
use hitl_op_sim::{spawn, Camera, CameraParams, ImageParams, Lighting, Scene, SpawnSet, World};
use hitl_schemas::{Header, Image, ImageEncoding};
use rand::SeedableRng;

const ROUNDS: usize = 9;

fn main() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/worlds/goto-tag.yaml"
    );
    let world = World::load(Path::new(path)).unwrap();
    let scene = Scene::new(&world);
    let camera_params = CameraParams::default();
    // Evaluation starts and points on the way in: the frames an episode sees.
    let mut cameras = Vec::new();
    for episode in 0..8 {
        let start = spawn::start(&world, &camera_params, SpawnSet::Eval, 1, episode);
        for fraction in [0.0, 0.35, 0.6] {
            let mut p = start.position + (world.tag_center() - start.position) * fraction;
            p.z = start.position.z;
            cameras.push(Camera::posed(&camera_params, p, start.yaw));
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let image_params = ImageParams::default();

    // Rendering.
    let mut frames: Vec<Vec<u8>> = Vec::new();
    let mut render_times = Vec::new();
    for round in 0..ROUNDS {
        let start = Instant::now();
        for camera in &cameras {
            let mut pixels = Vec::new();
            scene.render(
                camera,
                Lighting::NEUTRAL,
                &image_params,
                &mut rng,
                &mut pixels,
            );
            if round == 0 {
                frames.push(pixels);
            }
        }
        render_times.push(start.elapsed());
    }
    render_times.sort();
    let per_frame = render_times[ROUNDS / 2].as_secs_f64() / cameras.len() as f64;
    println!("| sim camera | frames | ms/frame (median of {ROUNDS}) | frames/s |");
    println!("|---|---|---|---|");
    println!(
        "| 640×480 mono8, blur {} px, noise {} | {} | {:.2} | {:.0} |",
        image_params.blur_px,
        image_params.noise,
        cameras.len(),
        per_frame * 1e3,
        1.0 / per_frame
    );

    // Detection on the same frames: operator vs C.
    let params = Params::default();
    let mut ours = Extractor::new(&params).unwrap();
    let images: Vec<Image> = frames
        .iter()
        .map(|f| Image {
            header: Header::default(),
            width: 640,
            height: 480,
            encoding: ImageEncoding::Mono8,
            data: f.clone().into(),
            chain: Default::default(),
        })
        .collect();
    let c = CDetector::new(&params);
    let mut buffers = frames.clone();
    let (mut c_times, mut our_times) = (
        vec![Vec::new(); images.len()],
        vec![Vec::new(); images.len()],
    );
    for _ in 0..ROUNDS {
        for (i, image) in images.iter().enumerate() {
            let (elapsed, found) = c.detect(&mut buffers[i], 640, 480);
            assert_eq!(found, 1, "the C detector missed frame {i}");
            c_times[i].push(elapsed);
            let start = Instant::now();
            let (_, features) = ours.extract(image).unwrap();
            our_times[i].push(start.elapsed());
            assert!(features.valid, "the operator missed frame {i}");
        }
    }
    let median_sum = |times: Vec<Vec<Duration>>| -> Duration {
        times
            .into_iter()
            .map(|mut t| {
                t.sort();
                t[t.len() / 2]
            })
            .sum()
    };
    let (c, o) = (median_sum(c_times), median_sum(our_times));
    let ms = |d: Duration| d.as_secs_f64() * 1e3 / images.len() as f64;
    println!();
    println!("| detector on sim frames | C apriltag_detector_detect (ms/frame) | apriltag operator (ms/frame) | ratio |");
    println!("|---|---|---|---|");
    println!(
        "| {} frames, median of {ROUNDS} | {:.3} | {:.3} | {:.3} |",
        images.len(),
        ms(c),
        ms(o),
        o.as_secs_f64() / c.as_secs_f64()
    );
}
