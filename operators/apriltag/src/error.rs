//! Everything that can go wrong in the apriltag operator, as one type (returned through
//! `NodeError::operator`, sources kept), and the reasons an image from a peer is refused.

use hitl_schemas::ImageEncoding;
use hitl_sdk::ParamsError;

use crate::admit::{MAX_PIXELS, MAX_SIDE};

#[derive(Debug, thiserror::Error)]
pub enum AprilTagError {
    /// The params break a rule of [`Params::check`](crate::Params::check).
    #[error("params: {0}")]
    Params(#[from] ParamsError),
    #[error("cannot create the AprilTag detector: {0}")]
    Detector(#[source] apriltag::Error),
    #[error("cannot allocate the detector's {width}×{height} image: {source}")]
    Buffer {
        width: usize,
        height: usize,
        #[source]
        source: apriltag::Error,
    },
    /// An image the detector is not given; the operator drops it and counts it.
    #[error(transparent)]
    Refused(#[from] RefusedImage),
}

/// Why an image was not given to the detector: any peer can send a well-typed but absurd
/// `Image`, and the C library crashes on some of them.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RefusedImage {
    /// Under `min_side` on a side: nothing there can hold a tag, and under 4 pixels a side
    /// after decimation (or narrower than the blur) the C library reads and writes out of bounds.
    #[error(
        "{width}×{height} image: too small to hold a tag (at least {min_side}×{min_side} with \
         these settings)"
    )]
    TooSmall {
        width: u32,
        height: u32,
        min_side: usize,
    },
    /// The C library asserts each side is under 32768; the pixel bound keeps one frame's copy
    /// to 64 MiB.
    #[error(
        "{width}×{height} image: larger than the detector takes (sides up to {MAX_SIDE}, at most \
         {MAX_PIXELS} pixels)"
    )]
    TooLarge { width: u32, height: u32 },
    #[error(
        "{width}×{height} {} image needs {expected} bytes, got {got}",
        name(*.encoding)
    )]
    DataLength {
        width: u32,
        height: u32,
        encoding: ImageEncoding,
        expected: usize,
        got: usize,
    },
    #[error(
        "{} images are not decoded by the apriltag operator; send mono8 or rgb8",
        name(*.encoding)
    )]
    Compressed { encoding: ImageEncoding },
}

/// The encoding as messages spell it.
fn name(encoding: ImageEncoding) -> &'static str {
    match encoding {
        ImageEncoding::Mono8 => "mono8",
        ImageEncoding::Rgb8 => "rgb8",
        ImageEncoding::Jpeg => "jpeg",
    }
}
