//! One image in, detections and features out: the operator's work without its I/O.

use apriltag::{Detector, DetectorBuilder, Family};
use hitl_schemas::{Features, Header, Image, ImageEncoding, TagDetection, TagDetections, Trace};
use schemars::JsonSchema;
use serde::Deserialize;

use crate::Params;

/// The tag families of the AprilTag library, by their usual names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, JsonSchema)]
pub enum TagFamily {
    #[serde(rename = "tag36h11")]
    Tag36h11,
    #[serde(rename = "tag25h9")]
    Tag25h9,
    #[serde(rename = "tag16h5")]
    Tag16h5,
    #[serde(rename = "tagStandard41h12")]
    TagStandard41h12,
}

impl TagFamily {
    pub fn name(self) -> &'static str {
        match self {
            TagFamily::Tag36h11 => "tag36h11",
            TagFamily::Tag25h9 => "tag25h9",
            TagFamily::Tag16h5 => "tag16h5",
            TagFamily::TagStandard41h12 => "tagStandard41h12",
        }
    }

    fn family(self) -> Family {
        match self {
            TagFamily::Tag36h11 => Family::tag_36h11(),
            TagFamily::Tag25h9 => Family::tag_25h9(),
            TagFamily::Tag16h5 => Family::tag_16h5(),
            TagFamily::TagStandard41h12 => Family::tag_standard_41h12(),
        }
    }
}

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
    family: TagFamily,
    target_id: Option<u32>,
    /// The detector's image, reused between frames of the same size.
    buffer: Option<apriltag::Image>,
}

/// The smallest image side the detector is given (a tag36h11 needs 10 pixels across to be read).
pub const MIN_SIDE: usize = 8;

impl Extractor {
    pub fn new(params: &Params) -> Result<Self, String> {
        let mut detector = DetectorBuilder::new()
            .add_family_bits(params.family.family(), 1)
            .build()
            .map_err(|e| format!("cannot create the AprilTag detector: {e:?}"))?;
        detector.set_decimation(params.decimate);
        detector.set_sigma(params.sigma);
        detector.set_thread_number(params.threads.max(1));
        detector.set_refine_edges(params.refine);
        Ok(Extractor {
            detector,
            family: params.family,
            target_id: params.target_id,
            buffer: None,
        })
    }

    /// Detects tags in `image`; `Err` names why the image cannot be used (size, encoding).
    pub fn extract(&mut self, image: &Image) -> Result<(TagDetections, Features), String> {
        let (width, height) = (image.width as usize, image.height as usize);
        if width < MIN_SIDE || height < MIN_SIDE {
            // A peer may send one: the C library crashes (SIGSEGV) on images under 3 rows, and
            // nothing this small can hold a tag.
            return Err(format!(
                "{width}×{height} image: too small to hold a tag (at least {MIN_SIDE}×{MIN_SIDE})"
            ));
        }
        let pixels = width.saturating_mul(height);
        match image.encoding {
            ImageEncoding::Mono8 if image.data.len() == pixels => {}
            ImageEncoding::Rgb8 if image.data.len() == pixels.saturating_mul(3) => {}
            ImageEncoding::Jpeg => {
                return Err(
                    "jpeg images are not decoded by the apriltag operator; send mono8 or rgb8"
                        .into(),
                )
            }
            encoding => {
                return Err(format!(
                    "{width}×{height} {encoding:?} needs {} bytes, got {}",
                    pixels.saturating_mul(channels(encoding)),
                    image.data.len()
                ))
            }
        }
        let buffer = buffer_for(&mut self.buffer, width, height)?;
        let stride = buffer.stride();
        let rows = buffer.as_slice_mut().chunks_mut(stride);
        if image.encoding == ImageEncoding::Rgb8 {
            for (row, pixels) in rows.zip(image.data.chunks_exact(width * 3)) {
                for (gray, rgb) in row.iter_mut().zip(pixels.chunks_exact(3)) {
                    // ITU-R BT.601 luma in fixed point.
                    *gray = ((u32::from(rgb[0]) * 77
                        + u32::from(rgb[1]) * 150
                        + u32::from(rgb[2]) * 29)
                        >> 8) as u8;
                }
            }
        } else {
            for (row, pixels) in rows.zip(image.data.chunks_exact(width)) {
                row[..width].copy_from_slice(pixels);
            }
        }
        let found = self.detector.detect(buffer);
        let detections: Vec<TagDetection> = found
            .iter()
            .map(|d| TagDetection {
                id: u32::try_from(d.id()).unwrap_or(u32::MAX),
                family: self.family.name().into(),
                corners_px: d.corners(),
                center_px: d.center(),
                decision_margin: d.decision_margin(),
            })
            .collect();
        let header = Header {
            seq: 0,
            stamp_ns: image.header.stamp_ns,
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
        let (values, valid) = match target {
            Some(tag) => {
                let mut values: Vec<f32> = tag
                    .corners_px
                    .iter()
                    .flat_map(|[x, y]| [(x / w) as f32, (y / h) as f32])
                    .collect();
                values.push((polygon_area(&tag.corners_px) / (w * h)) as f32);
                (values, true)
            }
            None => (vec![0.0; 9], false),
        };
        Features {
            header,
            source_seq: image.header.seq,
            values,
            names: feature_names(),
            valid,
            trace: Trace {
                camera_ns: image.header.stamp_ns,
                image_sent_ns: image.sent_ns,
                ..Trace::default()
            },
        }
    }
}

/// The detector's image for this size, reused while frames keep their size.
fn buffer_for(
    slot: &mut Option<apriltag::Image>,
    width: usize,
    height: usize,
) -> Result<&mut apriltag::Image, String> {
    let fits = slot
        .as_ref()
        .is_some_and(|b| b.width() == width && b.height() == height);
    if !fits {
        let buffer = apriltag::Image::zeros_with_alignment(width, height, 96)
            .map_err(|e| format!("cannot allocate a {width}×{height} image: {e:?}"))?;
        *slot = Some(buffer);
    }
    slot.as_mut().ok_or_else(|| "no image buffer".to_owned())
}

fn channels(encoding: ImageEncoding) -> usize {
    match encoding {
        ImageEncoding::Rgb8 => 3,
        _ => 1,
    }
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
