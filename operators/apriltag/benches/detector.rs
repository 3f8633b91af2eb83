//! The apriltag operator's time per frame against the C library's `apriltag_detector_detect`
//! called directly, on the same 640×480 frames, same settings, interleaved frame by frame.
//!
//! `cargo bench -p hitl-op-apriltag --bench detector` (docs/benchmarks.md). Budget: ≤ 5 % over.

#![allow(
    clippy::unwrap_used,
    reason = "a benchmark: a failure is a crash with its message"
)]

use std::time::{Duration, Instant};

use hitl_op_apriltag::{anchor::CDetector, render, Extractor, Params};
use hitl_schemas::Image;

const WIDTH: usize = 640;
const HEIGHT: usize = 480;
const ROUNDS: usize = 15;

/// Tags of several sizes at several places, as a camera approaching a target sees them.
fn frames() -> Vec<Image> {
    let mut frames = Vec::new();
    for (i, scale) in [6usize, 9, 12, 16, 20, 26, 32, 40].into_iter().enumerate() {
        let side = 10 * scale;
        let left = (37 * (i + 1) * 7) % (WIDTH - side).max(1);
        let top = (53 * (i + 1) * 5) % (HEIGHT - side).max(1);
        frames.push(render::tag36h11_on_canvas(i as i32, scale, left, top, WIDTH, HEIGHT).0);
    }
    frames
}

fn median(mut times: Vec<Duration>) -> Duration {
    times.sort();
    times[times.len() / 2]
}

fn main() {
    let params = Params::default();
    let frames = frames();
    let c = CDetector::new(&params);
    let mut ours = Extractor::new(&params).unwrap();
    // The anchor gets its own copy of each frame, wrapped outside its timing.
    let mut buffers: Vec<Vec<u8>> = frames.iter().map(|f| f.data.to_vec()).collect();
    let (mut c_times, mut our_times) = (
        vec![Vec::new(); frames.len()],
        vec![Vec::new(); frames.len()],
    );
    for _ in 0..ROUNDS {
        for (i, frame) in frames.iter().enumerate() {
            let (elapsed, found) = c.detect(&mut buffers[i], WIDTH, HEIGHT);
            assert_eq!(found, 1, "the C detector missed frame {i}");
            c_times[i].push(elapsed);
            let start = Instant::now();
            let (detections, features) = ours.extract(frame).unwrap();
            our_times[i].push(start.elapsed());
            assert!(
                features.valid && detections.detections.len() == 1,
                "the operator missed frame {i}"
            );
        }
    }
    let c_total: Duration = c_times.into_iter().map(median).sum();
    let our_total: Duration = our_times.into_iter().map(median).sum();
    let per_frame = |total: Duration| total.as_secs_f64() * 1e3 / frames.len() as f64;
    println!("| frames | C apriltag_detector_detect (ms/frame) | apriltag operator extract (ms/frame) | ratio |");
    println!("|---|---|---|---|");
    println!(
        "| {} × 640×480 mono8, median of {ROUNDS} | {:.3} | {:.3} | {:.3} |",
        frames.len(),
        per_frame(c_total),
        per_frame(our_total),
        our_total.as_secs_f64() / c_total.as_secs_f64()
    );
}
