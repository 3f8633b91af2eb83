//! The operator's params: every setting of the C library's detector (`apriltag_detector_t` and
//! its quad thresholds) and the family's error correction, each defaulting to the library's own
//! default, and the one place their ranges are checked.
//!
//! The defaults are those `apriltag_detector_create` sets and `apriltag_detector_add_family`
//! uses (`apriltag.c` and `apriltag.h` of the source vendored in `apriltag-sys` 0.3, AprilTag
//! 3.2.0); `tests/photos.rs` runs them against an independent binding of the library.

use hitl_sdk::ParamsError;
use schemars::JsonSchema;
use serde::Deserialize;

use crate::family::TagFamily;

#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Params {
    /// Tag family to detect.
    pub family: TagFamily,
    /// Bits of error the decoder corrects (`apriltag_detector_add_family_bits`): 0 to 3 and at
    /// most what the family's Hamming distance allows. Library default 2
    /// (`apriltag_detector_add_family`): fewer misses tags on real photographs, more costs
    /// memory (the decode table grows with the cube) and false positives.
    pub bits_corrected: u8,
    /// Find quads on the image decimated by this factor: faster, at the cost of range and
    /// corner accuracy (the bits are still decoded at full resolution). 1.5 or a whole number
    /// from 1 (full resolution) to 16. Library default 2.0 (`quad_decimate`).
    pub quad_decimate: f32,
    /// Gaussian blur, its standard deviation in pixels, of the image quads are found on; a
    /// negative value sharpens instead; 0 = neither. In [-10, 10]. Noisy images benefit from
    /// about 0.8. Library default 0.0 (`quad_sigma`).
    pub quad_sigma: f32,
    /// Detector threads, 1 to 64. Library default 1 (`nthreads`).
    pub nthreads: u8,
    /// Snap quad edges to strong gradients nearby: better corners, especially with decimation,
    /// for very little time. Library default on (`refine_edges`).
    pub refine_edges: bool,
    /// How much the tag's samples are sharpened before its bits are read: helps small tags, may
    /// not in odd or low light. In [0, 10]. Library default 0.25 (`decode_sharpening`).
    pub decode_sharpening: f64,
    /// Quads are rejected with fewer pixels than this on their edge. At most 2³¹−1. Library
    /// default 5 (`qtp.min_cluster_pixels`).
    pub min_cluster_pixels: u32,
    /// Corner candidates considered when fitting a quad to an outline, 4 to 100 (every four of
    /// them are tried: the cost grows with the fourth power). Library default 10
    /// (`qtp.max_nmaxima`).
    pub max_nmaxima: u16,
    /// Quads with a corner within this angle of straight (0° or 180°) are rejected; 0 rejects
    /// none. Degrees in [0, 90). Library default 10° (`qtp.cos_critical_rad = cos(10°)`).
    pub critical_angle_deg: f32,
    /// Largest mean squared error, in square pixels, of the lines fitted to a quad's edges:
    /// rejects outlines far from quads early. Positive. Library default 10.0
    /// (`qtp.max_line_fit_mse`).
    pub max_line_fit_mse: f32,
    /// How much brighter (grey levels, 0 to 255) a quad's white must be than its black. Library
    /// default 5 (`qtp.min_white_black_diff`).
    pub min_white_black_diff: u8,
    /// Deglitch (dilate and erode) the thresholded image: only for very noisy images. Library
    /// default off (`qtp.deglitch`).
    pub deglitch: bool,
    /// Id of the tag the features describe (an id of the family); absent = the most confident
    /// detection.
    pub target_id: Option<u32>,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            family: TagFamily::Tag36h11,
            bits_corrected: 2,
            quad_decimate: 2.0,
            quad_sigma: 0.0,
            nthreads: 1,
            refine_edges: true,
            decode_sharpening: 0.25,
            min_cluster_pixels: 5,
            max_nmaxima: 10,
            critical_angle_deg: 10.0,
            max_line_fit_mse: 10.0,
            min_white_black_diff: 5,
            deglitch: false,
            target_id: None,
        }
    }
}

/// The decode table may take this much memory: the C library `exit()`s the whole process when
/// it cannot allocate the table, and 3 bits on tag36h11 would want 1.2 GB. The library's
/// default, 2 bits, takes 37 MB on tag36h11 and 171 MB on tagStandard41h12.
pub const MAX_DECODE_TABLE_BYTES: u64 = 256 << 20;

impl Params {
    /// Every range and consistency rule of the params, each error naming its field.
    pub fn check(&self) -> Result<(), ParamsError> {
        self.check_error_correction()?;
        self.check_quad_detection()?;
        let family = self.family;
        if let Some(id) = self.target_id {
            if id >= family.codes() {
                return Err(ParamsError::invalid(
                    "target_id",
                    format!("{id} is not a {family} id (0 to {})", family.codes() - 1),
                ));
            }
        }
        Ok(())
    }

    /// `bits_corrected`: what the library supports, the family can tell apart, memory allows.
    fn check_error_correction(&self) -> Result<(), ParamsError> {
        let bits = self.bits_corrected;
        let family = self.family;
        if bits > 3 {
            return Err(ParamsError::invalid(
                "bits_corrected",
                format!("must be 0 to 3 (the C library corrects at most 3), got {bits}"),
            ));
        }
        if bits > family.max_bits_corrected() {
            return Err(ParamsError::invalid(
                "bits_corrected",
                format!(
                    "{family} (minimum Hamming distance {}) can tell codes apart with at most {} \
                     corrected bits, got {bits}",
                    family.min_hamming(),
                    family.max_bits_corrected()
                ),
            ));
        }
        let table = family.decode_table_bytes(bits);
        if table > MAX_DECODE_TABLE_BYTES {
            return Err(ParamsError::invalid(
                "bits_corrected",
                format!(
                    "{bits} bits on {family} need a {} MiB decode table, more than the {} MiB \
                     allowed",
                    table >> 20,
                    MAX_DECODE_TABLE_BYTES >> 20
                ),
            ));
        }
        Ok(())
    }

    /// The settings of finding and fitting quads, and of reading their bits.
    fn check_quad_detection(&self) -> Result<(), ParamsError> {
        let decimate = self.quad_decimate;
        let whole = decimate.fract() == 0.0 && (1.0..=16.0).contains(&decimate);
        if !(whole || decimate == 1.5) {
            return Err(ParamsError::invalid(
                "quad_decimate",
                format!(
                    "must be 1.5 or a whole number from 1 to 16 (the C library decimates by the \
                     whole part but scales corners back by the value), got {decimate}"
                ),
            ));
        }
        within("quad_sigma", f64::from(self.quad_sigma), -10.0, 10.0)?;
        if !(1..=64).contains(&self.nthreads) {
            return Err(ParamsError::invalid(
                "nthreads",
                format!("must be 1 to 64, got {}", self.nthreads),
            ));
        }
        within("decode_sharpening", self.decode_sharpening, 0.0, 10.0)?;
        if i32::try_from(self.min_cluster_pixels).is_err() {
            return Err(ParamsError::invalid(
                "min_cluster_pixels",
                format!(
                    "must be at most {}, got {}",
                    i32::MAX,
                    self.min_cluster_pixels
                ),
            ));
        }
        if !(4..=100).contains(&self.max_nmaxima) {
            return Err(ParamsError::invalid(
                "max_nmaxima",
                format!(
                    "must be 4 (a quad's corners) to 100, got {}",
                    self.max_nmaxima
                ),
            ));
        }
        let angle = self.critical_angle_deg;
        if !(angle.is_finite() && (0.0..90.0).contains(&angle)) {
            return Err(ParamsError::invalid(
                "critical_angle_deg",
                format!("must be degrees in [0, 90), got {angle}"),
            ));
        }
        let mse = self.max_line_fit_mse;
        if !(mse.is_finite() && mse > 0.0) {
            return Err(ParamsError::invalid(
                "max_line_fit_mse",
                format!("must be a positive number of square pixels, got {mse}"),
            ));
        }
        Ok(())
    }
}

/// `value` is finite and in [`lo`, `hi`].
fn within(field: &str, value: f64, lo: f64, hi: f64) -> Result<(), ParamsError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(ParamsError::invalid(
            field,
            format!("must be in [{lo}, {hi}], got {value}"),
        ))
    }
}
