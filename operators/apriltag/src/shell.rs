//! The operator: images in, features and detections out, absurd images counted and dropped.

use std::path::Path;

use hitl_schemas::{Features, Image, TagDetections};
use hitl_sdk::{Cause, In, Node, NodeError, Operator, Out, ParamsError, PortSpec, Rejects};

use crate::{AprilTagError, Extractor, Params};

pub struct AprilTag;

const IMAGE: In<Image> = In::latest("image");
const DETECTIONS: Out<TagDetections> = Out::new("detections");
const FEATURES: Out<Features> = Out::new("features");

impl Operator for AprilTag {
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Follows;
    const KIND: &'static str = "apriltag";
    const SUMMARY: &'static str =
        "AprilTag detections and the tag feature vector from camera images";
    type Params = Params;
    /// The params themselves once checked: the detector is built from them in `run` (not
    /// here, where `hitl-flow check` would allocate its decode table).
    type Config = Params;

    fn inputs() -> Vec<PortSpec> {
        vec![IMAGE.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![DETECTIONS.spec(), FEATURES.spec()]
    }

    fn configure(params: Params, _base: &Path) -> Result<Params, ParamsError> {
        params.check()?;
        Ok(params)
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let mut extractor = Extractor::new(&params).map_err(NodeError::operator)?;
        let mut images = node.input_for(IMAGE)?;
        let mut detections_out = node.output_for(DETECTIONS)?;
        let mut features_out = node.output_for(FEATURES)?;
        let mut rejects = Rejects::default();
        while let Some(event) = images.next_event() {
            // Stamped on arrival, as every other stage is, not after the wake-up and decode.
            let (image, received_ns) = (event.value, event.received_ns);
            match extractor.extract(&image) {
                Ok((detections, features)) => {
                    // Features first: they are on the way to a vehicle command.
                    features_out.send_from(Cause::of(&image, received_ns), features)?;
                    detections_out.send(detections)?;
                }
                Err(AprilTagError::Refused(why)) => {
                    rejects.reject(
                        IMAGE.name(),
                        format_args!("image {}: {why}", image.header.seq),
                    );
                }
                Err(error) => return Err(NodeError::operator(error)),
            }
        }
        if let Some(summary) = rejects.summary() {
            tracing::info!("{summary}");
        }
        Ok(())
    }
}
