//! `apriltag`: finds AprilTags in camera images with the AprilTag C library and publishes the
//! detections and the policy's feature vector — the tag's four corners normalised by image width
//! and height, then the tag's area as a fraction of the image (thesis §5.2.3). When the tag is not
//! visible the features say so (`valid: false`, zeros) rather than going silent.

pub mod anchor;
mod extract;
pub mod render;

use hitl_runtime::{Node, NodeError, Operator, PortSpec};
use hitl_schemas::{Features, Image, TagDetections};
use schemars::JsonSchema;
use serde::Deserialize;

pub use extract::{feature_names, Extractor, TagFamily};

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Params {
    /// Tag family to detect.
    pub family: TagFamily,
    /// Detect on an image decimated by this factor (faster, less range); 1.0 = full resolution.
    pub decimate: f32,
    /// Gaussian blur (pixels) before detection; 0 = none. Helps on noisy images.
    pub sigma: f32,
    /// Detector threads.
    pub threads: u8,
    /// Snap quad edges to strong gradients (better corners, a little slower).
    pub refine: bool,
    /// Id of the tag the features describe; absent = the most confident detection.
    pub target_id: Option<u32>,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            family: TagFamily::Tag36h11,
            decimate: 2.0,
            sigma: 0.0,
            threads: 1,
            refine: true,
            target_id: None,
        }
    }
}

pub struct AprilTag;

impl Operator for AprilTag {
    const KIND: &'static str = "apriltag";
    const SUMMARY: &'static str =
        "AprilTag detections and the tag feature vector from camera images";
    type Params = Params;

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::of::<Image>("image")]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![
            PortSpec::of::<TagDetections>("detections"),
            PortSpec::of::<Features>("features"),
        ]
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let mut extractor = Extractor::new(&params).map_err(NodeError::Failed)?;
        let mut images = node.input::<Image>("image")?;
        let mut detections_out = node.output::<TagDetections>("detections")?;
        let mut features_out = node.output::<Features>("features")?;
        while let Some(event) = images.next_event() {
            // Stamped on arrival, as every other stage is, not after the wake-up and decode.
            let (image, received_ns) = (event.value, event.received_ns);
            match extractor.extract(&image) {
                Ok((detections, mut features)) => {
                    // Features first: they are on the way to a vehicle command.
                    features.trace.image_received_ns = received_ns;
                    features.trace.features_ns = hitl_runtime::now_ns();
                    features_out.send(features)?;
                    detections_out.send(detections)?;
                }
                Err(problem) => tracing::warn!("image {} skipped: {problem}", image.header.seq),
            }
        }
        Ok(())
    }
}
