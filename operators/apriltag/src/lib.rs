//! `apriltag`: finds AprilTags in camera images with the AprilTag C library and publishes the
//! detections and the policy's feature vector — the tag's four corners normalised by image width
//! and height, then the tag's area as a fraction of the image (thesis §5.2.3). When the tag is not
//! visible the features say so (`valid: false`, zeros) rather than going silent. Every setting of
//! the library's detector is a param, defaulting to the library's own default.

mod admit;
pub mod anchor;
mod detector;
mod error;
mod extract;
mod family;
mod params;
pub mod render;
mod shell;

pub use admit::{MAX_PIXELS, MAX_SIDE, MIN_SIDE};
pub use error::{AprilTagError, RefusedImage};
pub use extract::Extractor;
pub use family::TagFamily;
pub use params::{Params, MAX_DECODE_TABLE_BYTES};
pub use shell::AprilTag;
