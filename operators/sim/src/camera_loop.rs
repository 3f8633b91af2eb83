//! The camera loop: on its own thread at the camera's rate, it takes the vehicle's latest pose,
//! renders the frame, publishes it, and writes sample frames to disk when asked.

use std::{sync::Arc, time::Duration};

use hitl_schemas::{Image, ImageEncoding};
use hitl_sdk::{Node, NodeError};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::{
    camera::Camera,
    flight::stamped,
    frames,
    render::{Lighting, Scene},
    validate, Params, SimError, World,
};

/// What the camera thread needs of the physics state.
#[derive(Debug, Clone, Copy)]
pub(crate) struct View {
    pub position: Vector3<f64>,
    pub yaw: f64,
    pub lighting: Lighting,
    pub stamp_ns: u64,
}

pub(crate) fn spawn(
    node: &Node,
    params: &Params,
    world: &World,
    mut image_out: hitl_sdk::Output<Image>,
    view: Arc<crate::shutter::Shutter>,
) -> Result<std::thread::JoinHandle<Result<(), NodeError>>, NodeError> {
    let scene = Scene::new(world);
    let corners = world.tag_corners();
    let camera_params = params.camera.clone();
    let image_params = params.image.clone();
    let frames_dir = params.write_frames.clone();
    let write_every = u64::from(params.write_every.max(1));
    let mut rate = validate::rate("camera.rate_hz", camera_params.rate_hz)?;
    let running = node.running_flag();
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed.wrapping_add(1));
    let thread = std::thread::Builder::new().name("sim-camera".into());
    let camera = thread.spawn(move || {
        // `up` runs the sim at real-time priority for its commands' sake; rendering is long
        // compute that must not starve the machine, so this thread runs as any other.
        if let Err(e) = hitl_sdk::leave_real_time() {
            tracing::warn!("the camera thread keeps the sim's real-time priority: {e}");
        }
        let mut pixels = Vec::new();
        let mut frames_failed = false;
        while running.is_running() {
            rate.sleep();
            // The next physics step's view (at most 50 ms away, even when physics stalls).
            let v = view.next_view(Duration::from_millis(50));
            let camera = Camera::posed(&camera_params, v.position, v.yaw);
            scene.render(&camera, v.lighting, &image_params, &mut rng, &mut pixels);
            let seq = image_out.next_seq();
            if let Some(dir) = frames_dir
                .as_deref()
                .filter(|_| seq.is_multiple_of(write_every))
            {
                if let Err(e) =
                    frames::write(dir, seq, &camera, &pixels, &v.position, v.yaw, &corners)
                {
                    if !frames_failed {
                        tracing::warn!("cannot write frames to {}: {e}", dir.display());
                        frames_failed = true;
                    }
                }
            }
            image_out.send(Image {
                header: stamped(v.stamp_ns),
                width: camera.width,
                height: camera.height,
                encoding: ImageEncoding::Mono8,
                data: std::mem::take(&mut pixels).into(),
                // Begun by the SDK at the exposure's stamp; the sim's hop is the rendering.
                chain: Default::default(),
            })?;
        }
        Ok(())
    });
    camera.map_err(|e| NodeError::operator(SimError::CameraThread(e)))
}
