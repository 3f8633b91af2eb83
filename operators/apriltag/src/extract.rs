//! One image in, detections and features out: the operator's work without its I/O.

use apriltag::Detector;
use hitl_schemas::{Features, Header, Image, TagDetection, TagDetections};

use crate::{
    admit::{copy_grey, Admission},
    detector,
    error::AprilTagError,
    Params, TagFamily,
};

/// A configured detector and the choice of target tag.
pub struct Extractor {
    detector: Detector,
    admission: Admission,
    family: TagFamily,
    target_id: Option<u32>,
    /// The detector's image, reused between frames of the same size.
    buffer: Option<apriltag::Image>,
}

impl Extractor {
    /// A detector for `params`, which must pass [`Params::check`].
    pub fn new(params: &Params) -> Result<Self, AprilTagError> {
        Ok(Extractor {
            detector: detector::build(params)?,
            admission: Admission::new(params),
            family: params.family,
            target_id: params.target_id,
            buffer: None,
        })
    }

    /// Detects tags in `image`. An image the detector cannot be given (size, data length,
    /// encoding) is [`AprilTagError::Refused`] with the reason; the features are always finite.
    pub fn extract(&mut self, image: &Image) -> Result<(TagDetections, Features), AprilTagError> {
        let (width, height) = self.admission.check(image)?;
        let buffer = buffer_for(&mut self.buffer, width, height)?;
        let stride = buffer.stride();
        copy_grey(image, width, buffer.as_slice_mut(), stride);
        let detections: Vec<TagDetection> = self
            .detector
            .detect(buffer)
            .iter()
            .map(|d| TagDetection {
                id: u32::try_from(d.id()).unwrap_or(u32::MAX),
                family: self.family.name().into(),
                corners_px: d.corners(),
                center_px: d.center(),
                decision_margin: d.decision_margin(),
            })
            // A degenerate homography could place a corner at infinity; nothing non-finite
            // leaves the operator.
            .filter(finite)
            .collect();
        let header = Header {
            seq: 0,
            stamp_ns: image.header.stamp_ns,
            ..Default::default()
        };
        let features = self.features(&detections, image, header);
        let detections = TagDetections {
            header,
            image_seq: image.header.seq,
            image_width: image.width,
            image_height: image.height,
            detections,
        };
        Ok((detections, features))
    }

    fn features(&self, detections: &[TagDetection], image: &Image, header: Header) -> Features {
        let target = detections
            .iter()
            .filter(|d| self.target_id.is_none_or(|id| id == d.id))
            .max_by(|a, b| a.decision_margin.total_cmp(&b.decision_margin));
        // The SDK's send_from carries the image's chain on.
        Features::of_tag(
            target.map(|tag| &tag.corners_px),
            image.width,
            image.height,
            header,
            image.header.seq,
        )
    }
}

fn finite(d: &TagDetection) -> bool {
    d.corners_px
        .iter()
        .chain([&d.center_px])
        .flatten()
        .all(|v| v.is_finite())
        && d.decision_margin.is_finite()
}

/// The detector's image for this size, reused while frames keep their size.
fn buffer_for(
    slot: &mut Option<apriltag::Image>,
    width: usize,
    height: usize,
) -> Result<&mut apriltag::Image, AprilTagError> {
    let buffer = match slot.take() {
        Some(buffer) if buffer.width() == width && buffer.height() == height => buffer,
        old => {
            // Freed before the new one is allocated: a peer alternating sizes costs one buffer.
            drop(old);
            apriltag::Image::zeros_with_alignment(width, height, 96).map_err(|source| {
                AprilTagError::Buffer {
                    width,
                    height,
                    source,
                }
            })?
        }
    };
    Ok(slot.insert(buffer))
}
