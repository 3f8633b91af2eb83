//! The apriltag operator's time per frame against the C library's `apriltag_detector_detect`
//! called directly, on the same 640×480 frames, same settings, interleaved frame by frame.
//!
//! `cargo bench -p hitl-op-apriltag --bench detector` (docs/benchmarks.md). Budget: ≤ 5 % over.

#![expect(unsafe_code, reason = "the anchor is the C library called directly")]
#![allow(
    clippy::unwrap_used,
    reason = "a benchmark: a failure is a crash with its message"
)]

use std::time::{Duration, Instant};

use hitl_op_apriltag::{render, Extractor, Params};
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

/// The anchor: the C detector with the settings `Params::default()` gives the operator.
struct CDetector {
    td: *mut apriltag_sys::apriltag_detector_t,
}

impl CDetector {
    fn new(params: &Params) -> Self {
        // SAFETY: plain C constructors; the detector owns the family until destroyed.
        unsafe {
            let td = apriltag_sys::apriltag_detector_create();
            apriltag_sys::apriltag_detector_add_family_bits(td, apriltag_sys::tag36h11_create(), 1);
            (*td).quad_decimate = params.decimate;
            (*td).quad_sigma = params.sigma;
            (*td).nthreads = i32::from(params.threads);
            (*td).refine_edges = i32::from(params.refine);
            CDetector { td }
        }
    }

    /// Times one `apriltag_detector_detect` on a prepared image; returns (time, detections).
    fn detect(&self, image: &mut apriltag_sys::image_u8_t) -> (Duration, i32) {
        // SAFETY: `image` is a valid image_u8 over a live buffer; detections are destroyed.
        unsafe {
            let start = Instant::now();
            let detections = apriltag_sys::apriltag_detector_detect(self.td, image);
            let elapsed = start.elapsed();
            let n = (*detections).size;
            apriltag_sys::apriltag_detections_destroy(detections);
            (elapsed, n)
        }
    }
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
    // The anchor gets each frame as the C library wants it, prepared outside its timing.
    let mut buffers: Vec<Vec<u8>> = frames.iter().map(|f| f.data.to_vec()).collect();
    let mut c_images: Vec<apriltag_sys::image_u8_t> = buffers
        .iter_mut()
        .map(|b| apriltag_sys::image_u8_t {
            width: WIDTH as i32,
            height: HEIGHT as i32,
            stride: WIDTH as i32,
            buf: b.as_mut_ptr(),
        })
        .collect();
    let (mut c_times, mut our_times) = (
        vec![Vec::new(); frames.len()],
        vec![Vec::new(); frames.len()],
    );
    for _ in 0..ROUNDS {
        for (i, frame) in frames.iter().enumerate() {
            let (elapsed, found) = c.detect(&mut c_images[i]);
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
