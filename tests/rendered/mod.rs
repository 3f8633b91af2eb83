//! A frame the sim renders, as the `Image` its camera publishes: shared by the tests that run
//! the real detector on rendered frames (`detect_rendered`, `tag_view`).

use hitl_op_apriltag::Extractor;
use hitl_op_sim::{Camera, CameraParams, ImageParams, Lighting, Scene};
use hitl_schemas::{Header, Image, ImageEncoding, TagDetections};
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;

/// Renders what `camera` sees of `scene` as mono8 image number `seq`.
pub fn frame(
    scene: &Scene,
    camera: &Camera,
    lighting: Lighting,
    params: &ImageParams,
    rng: &mut ChaCha8Rng,
    seq: u64,
) -> Image {
    let mut pixels = Vec::new();
    scene.render(camera, lighting, params, rng, &mut pixels);
    Image {
        header: Header {
            seq,
            stamp_ns: 1,
            ..Default::default()
        },
        width: camera.width,
        height: camera.height,
        encoding: ImageEncoding::Mono8,
        data: pixels.into(),
        chain: Default::default(),
    }
}

/// What the detector finds in the frame the sim's default camera renders from this pose (neutral
/// light, the default degradations), with that camera.
pub fn detect(
    extractor: &mut Extractor,
    scene: &Scene,
    position: Vector3<f64>,
    yaw: f64,
    rng: &mut ChaCha8Rng,
    seq: u64,
) -> (Camera, TagDetections) {
    let camera = Camera::posed(&CameraParams::default(), position, yaw);
    let image = frame(
        scene,
        &camera,
        Lighting::NEUTRAL,
        &ImageParams::default(),
        rng,
        seq,
    );
    let (detections, _) = extractor
        .extract(&image)
        .unwrap_or_else(|e| panic!("the detector refused a rendered frame: {e}"));
    (camera, detections)
}
