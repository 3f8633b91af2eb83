//! The C library's detector with every setting of [`Params`]: one function writes them, for the
//! operator's detector and the benchmark anchor alike, so the two cannot drift apart.

use std::ffi::c_int;

use apriltag::{Detector, DetectorBuilder};
use apriltag_sys::{apriltag_detector_t, apriltag_quad_thresh_params};

use crate::{error::AprilTagError, Params};

/// A detector for `params` (checked first: the C library exits the process on a decode table
/// it cannot allocate).
pub(crate) fn build(params: &Params) -> Result<Detector, AprilTagError> {
    params.check()?;
    let detector = DetectorBuilder::new()
        .add_family_bits(params.family.create(), usize::from(params.bits_corrected))
        .build()
        .map_err(AprilTagError::Detector)?;
    let td = detector.into_raw();
    #[expect(
        unsafe_code,
        reason = "the settings the Rust binding has no setter for"
    )]
    // SAFETY: `td` is the live detector just built, used by nothing else; `from_raw` takes back
    // the ownership `into_raw` gave up (and `td` is not null).
    unsafe {
        configure(td.as_ptr(), params);
        Ok(Detector::from_raw(td.as_ptr()))
    }
}

/// Writes every detector setting of `params` into `td` (the family and its error correction
/// are set when the family is added).
///
/// # Safety
/// `td` points to a live `apriltag_detector_t` that no detection is running on.
#[expect(unsafe_code, reason = "writing the C detector's settings")]
pub(crate) unsafe fn configure(td: *mut apriltag_detector_t, params: &Params) {
    // The C library keeps the cosine of the critical angle (computed in double, as
    // `apriltag_detector_create` does for its 10°).
    let critical_rad = f64::from(params.critical_angle_deg).to_radians();
    // SAFETY: the caller's promise.
    let td = unsafe { &mut *td };
    td.nthreads = c_int::from(params.nthreads);
    td.quad_decimate = params.quad_decimate;
    td.quad_sigma = params.quad_sigma;
    td.refine_edges = c_int::from(params.refine_edges);
    td.decode_sharpening = params.decode_sharpening;
    td.debug = 0;
    td.qtp = apriltag_quad_thresh_params {
        // Checked to fit; saturating keeps an unchecked value in range all the same.
        min_cluster_pixels: c_int::try_from(params.min_cluster_pixels).unwrap_or(c_int::MAX),
        max_nmaxima: c_int::from(params.max_nmaxima),
        critical_rad: critical_rad as f32,
        cos_critical_rad: critical_rad.cos() as f32,
        max_line_fit_mse: params.max_line_fit_mse,
        min_white_black_diff: c_int::from(params.min_white_black_diff),
        deglitch: c_int::from(params.deglitch),
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The settings of a C detector, as comparable numbers.
    fn settings(td: &apriltag_detector_t) -> Vec<f64> {
        let q = &td.qtp;
        vec![
            f64::from(td.nthreads),
            f64::from(td.quad_decimate),
            f64::from(td.quad_sigma),
            f64::from(td.refine_edges),
            td.decode_sharpening,
            f64::from(td.debug),
            f64::from(q.min_cluster_pixels),
            f64::from(q.max_nmaxima),
            f64::from(q.cos_critical_rad),
            f64::from(q.max_line_fit_mse),
            f64::from(q.min_white_black_diff),
            f64::from(q.deglitch),
        ]
    }

    #[test]
    fn the_default_params_are_the_c_librarys_defaults() {
        #[expect(unsafe_code, reason = "comparing with the C library's own defaults")]
        // SAFETY: a fresh detector, read, configured, read and destroyed once.
        unsafe {
            let td = apriltag_sys::apriltag_detector_create();
            let library = settings(&*td);
            configure(td, &Params::default());
            let ours = settings(&*td);
            apriltag_sys::apriltag_detector_destroy(td);
            assert_eq!(ours, library);
        }
    }
}
