use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{message::message, Chain, Header};

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TagDetection {
    pub id: u32,
    pub family: String,
    /// Corners in pixels, counter-clockwise from bottom left as the AprilTag library reports them.
    pub corners_px: [[f64; 2]; 4],
    pub center_px: [f64; 2],
    pub decision_margin: f32,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TagDetections {
    pub header: Header,
    /// `seq` of the image these detections come from.
    pub image_seq: u64,
    pub image_width: u32,
    pub image_height: u32,
    pub detections: Vec<TagDetection>,
}
message!(TagDetections);

/// A feature vector for a policy, with a name per element.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Features {
    pub header: Header,
    /// `seq` of the message the features were computed from.
    pub source_seq: u64,
    pub values: Vec<f32>,
    pub names: Vec<String>,
    /// False when the thing the features describe (the tag) is not visible; `values` are then zeros.
    pub valid: bool,
    /// The way from the camera to these features (`header.stamp_ns` is the camera frame's
    /// stamp).
    #[serde(default)]
    pub chain: Chain,
}
message!(chained Features, crate::Delivery::Stream, 1 << 20);

impl Features {
    /// Names of a tag's feature vector, in order: the four corners (x, y) as fractions of the
    /// image's width and height, then the share of the image the tag covers. The policy is
    /// trained on this layout, whoever computes it (the AprilTag operator from pixels, the sim
    /// from its camera model).
    pub fn tag_names() -> Vec<String> {
        let mut names: Vec<String> = (0..4)
            .flat_map(|i| [format!("corner{i}_x"), format!("corner{i}_y")])
            .collect();
        names.push("area_fraction".into());
        names
    }

    /// A tag's features from its corners in pixels (counter-clockwise from bottom left, as the
    /// AprilTag library reports them) in a `width` × `height` image; `None`, or a corner so far
    /// out that a value is not finite, is no tag to steer by: zeros and `valid: false`.
    pub fn of_tag(
        corners_px: Option<&[[f64; 2]; 4]>,
        width: u32,
        height: u32,
        header: Header,
        source_seq: u64,
    ) -> Features {
        let (w, h) = (f64::from(width.max(1)), f64::from(height.max(1)));
        let values = corners_px.map(|corners| {
            let mut values: Vec<f32> = corners
                .iter()
                .flat_map(|[x, y]| [(x / w) as f32, (y / h) as f32])
                .collect();
            values.push((polygon_area(corners) / (w * h)) as f32);
            values
        });
        let (values, valid) = match values {
            Some(values) if values.iter().all(|v| v.is_finite()) => (values, true),
            _ => (vec![0.0; 9], false),
        };
        Features {
            header,
            source_seq,
            values,
            names: Features::tag_names(),
            valid,
            chain: Chain::default(),
        }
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

    #[test]
    fn a_tag_is_normalised_and_no_tag_or_an_absurd_one_is_invalid() {
        let square = [[0.0, 0.0], [64.0, 0.0], [64.0, 48.0], [0.0, 48.0]];
        let f = Features::of_tag(Some(&square), 640, 480, Header::default(), 7);
        assert!(f.valid);
        assert_eq!(f.source_seq, 7);
        assert_eq!(f.values, vec![0.0, 0.0, 0.1, 0.0, 0.1, 0.1, 0.0, 0.1, 0.01]);
        assert_eq!(f.names.len(), f.values.len());
        let none = Features::of_tag(None, 640, 480, Header::default(), 0);
        assert_eq!((none.valid, none.values), (false, vec![0.0; 9]));
        let far = [[1e300, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        assert!(!Features::of_tag(Some(&far), 640, 480, Header::default(), 0).valid);
        assert!(!Features::of_tag(Some(&square), 0, 0, Header::default(), 0)
            .values
            .is_empty());
    }
}
