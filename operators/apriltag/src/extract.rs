//! One image in, detections and features out: the operator's work without its I/O.

use apriltag::Detector;
use hitl_schemas::{Features, Header, Image, TagDetection, TagDetections};

use crate::{
    admit::{copy_grey, Admission},
    detector,
    error::AprilTagError,
    Params, TagFamily,
};

/// Names of the feature vector's elements, in order.
pub fn feature_names() -> Vec<String> {
    let mut names: Vec<String> = (0..4)
        .flat_map(|i| [format!("corner{i}_x"), format!("corner{i}_y")])
        .collect();
    names.push("area_fraction".into());
    names
}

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
        let (w, h) = (
            f64::from(image.width.max(1)),
            f64::from(image.height.max(1)),
        );
        let values = target.map(|tag| {
            let mut values: Vec<f32> = tag
                .corners_px
                .iter()
                .flat_map(|[x, y]| [(x / w) as f32, (y / h) as f32])
                .collect();
            values.push((polygon_area(&tag.corners_px) / (w * h)) as f32);
            values
        });
        // A corner far outside the image overflows f32: such a tag is not one to steer by.
        let (values, valid) = match values {
            Some(values) if values.iter().all(|v| v.is_finite()) => (values, true),
            _ => (vec![0.0; 9], false),
        };
        Features {
            header,
            source_seq: image.header.seq,
            values,
            names: feature_names(),
            valid,
            // The SDK's send_from carries the image's chain on.
            chain: Default::default(),
        }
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

/// Area of a quadrilateral (shoelace formula), in square pixels.
fn polygon_area(corners: &[[f64; 2]; 4]) -> f64 {
    let twice: f64 = (0..4)
        .map(|i| {
            let ([x0, y0], [x1, y1]) = (corners[i], corners[(i + 1) % 4]);
            x0 * y1 - x1 * y0
        })
        .sum();
    twice.abs() / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_of_an_axis_aligned_square() {
        assert_eq!(
            polygon_area(&[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]),
            100.0
        );
    }
}
