//! The benchmark anchor: the AprilTag C library's `apriltag_detector_detect` called directly,
//! with the settings the operator would use, on frames prepared outside the timing. Benchmarks
//! (this crate's and the sim's) time the operator against it on the same frames.

use std::time::{Duration, Instant};

use crate::{detector, Params};

/// The C detector configured like the operator with `params`.
pub struct CDetector {
    td: *mut apriltag_sys::apriltag_detector_t,
}

impl CDetector {
    /// The C detector with every setting of `params` (which should pass
    /// [`Params::check`]: the C library exits the process on a decode table it cannot allocate),
    /// written by the same code as the operator's.
    pub fn new(params: &Params) -> Self {
        use apriltag::families::ApriltagFamily;
        let family = params.family.create().into_raw();
        #[expect(unsafe_code, reason = "the anchor is the C library called directly")]
        // SAFETY: plain C constructors; the detector frees the family's decode table when
        // destroyed (the family itself is leaked: a few kB per benchmark).
        unsafe {
            let td = apriltag_sys::apriltag_detector_create();
            apriltag_sys::apriltag_detector_add_family_bits(
                td,
                family,
                i32::from(params.bits_corrected),
            );
            detector::configure(td, params);
            CDetector { td }
        }
    }

    /// Times one detection on a mono8 `width`×`height` frame; returns (time, detections found),
    /// or nothing found for a buffer smaller than the frame. The frame is wrapped (not copied)
    /// before the clock starts.
    pub fn detect(&self, pixels: &mut [u8], width: usize, height: usize) -> (Duration, usize) {
        if pixels.len() < width * height {
            return (Duration::ZERO, 0);
        }
        let mut image = apriltag_sys::image_u8_t {
            width: width as i32,
            height: height as i32,
            stride: width as i32,
            buf: pixels.as_mut_ptr(),
        };
        #[expect(unsafe_code, reason = "the anchor is the C library called directly")]
        // SAFETY: `image` is a valid image_u8 over a live buffer of at least width×height bytes;
        // the detections are destroyed exactly once.
        unsafe {
            // wall clock: how long the C library takes, not flow time
            let start = Instant::now();
            let detections = apriltag_sys::apriltag_detector_detect(self.td, &mut image);
            let elapsed = start.elapsed();
            let n = usize::try_from((*detections).size).unwrap_or(0);
            apriltag_sys::apriltag_detections_destroy(detections);
            (elapsed, n)
        }
    }
}

impl Drop for CDetector {
    fn drop(&mut self) {
        #[expect(unsafe_code, reason = "the anchor is the C library called directly")]
        // SAFETY: `td` came from apriltag_detector_create and is destroyed once.
        unsafe {
            apriltag_sys::apriltag_detector_destroy(self.td)
        }
    }
}
