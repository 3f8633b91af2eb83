//! The camera thread: renders each view the sim's loop hands it, publishes the frame, and writes
//! sample frames to disk when asked. The sim's own event loop is the camera's clock: its camera
//! timer steps the physics to the frame's instant and hands that view over, so a frame shows
//! the vehicle as it was when rendering began, with no second clock to align. A view that comes
//! while the thread is still rendering the last one is not queued but skipped (and counted by
//! the loop): a frame is either fresh or not rendered.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError};

use hitl_schemas::{Image, ImageEncoding};
use hitl_sdk::NodeError;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use hitl_pinhole::Camera;

use crate::{
    flight::stamped,
    frames,
    pyflyt::CameraWorker,
    render::{Lighting, Scene},
    Params, SimError, World,
};

/// What the camera thread needs of the physics state.
#[derive(Debug, Clone, Copy)]
pub(crate) struct View {
    pub position: Vector3<f64>,
    pub yaw: f64,
    pub lighting: Lighting,
    pub stamp_ns: u64,
}

/// The sim loop's end of the camera: hands views over, counts the ones the camera was too busy
/// for. Dropping it ends the camera thread.
pub(crate) struct Shutter {
    views: SyncSender<View>,
    /// In flow time (`clock: sim`): the camera's word that a frame went out, and how many it
    /// still owes. Every frame is rendered, and a step ends only once they are out.
    lockstep: Option<(Receiver<()>, u64)>,
    pub taken: u64,
    pub skipped: u64,
}

impl Shutter {
    /// Hands `view` to the camera if it is waiting for one; else the frame is skipped (in flow
    /// time it waits for the camera instead: time stands still meanwhile). False once the
    /// camera thread has ended (it failed: its error is reported when it is joined).
    pub(crate) fn expose(&mut self, view: View) -> bool {
        if let Some((_, owed)) = &mut self.lockstep {
            if self.views.send(view).is_err() {
                return false;
            }
            *owed += 1;
            self.taken += 1;
            return true;
        }
        match self.views.try_send(view) {
            Ok(()) => self.taken += 1,
            Err(TrySendError::Full(_)) => self.skipped += 1,
            Err(TrySendError::Disconnected(_)) => return false,
        }
        true
    }

    /// In flow time: waits until every exposed frame has been published. False once the
    /// camera thread has ended.
    pub(crate) fn developed(&mut self) -> bool {
        let Some((done, owed)) = &mut self.lockstep else {
            return true;
        };
        while *owed > 0 {
            if done.recv().is_err() {
                return false;
            }
            *owed -= 1;
        }
        true
    }
}

pub(crate) type CameraThread = std::thread::JoinHandle<Result<(), NodeError>>;

/// What draws the frames.
pub(crate) enum Painter {
    /// The sim's own ray caster.
    Scene(Scene),
    /// pybullet, in the PyFlyt engine's camera process.
    Pyflyt(CameraWorker),
}

/// Starts the camera thread, which renders what the returned [`Shutter`] exposes.
pub(crate) fn spawn(
    params: &Params,
    world: &World,
    painter: Painter,
    image_out: hitl_sdk::Output<Image>,
    lockstep: bool,
) -> Result<(Shutter, CameraThread), NodeError> {
    // A rendezvous: a view is handed over only to a camera waiting for one.
    let (views, exposed) = std::sync::mpsc::sync_channel(0);
    let (published, done) = if lockstep {
        // The loop takes these at every sync, 20 ms of flow time apart: at most 20 frames at
        // the fastest camera (1 kHz), so the camera never waits on this bound.
        let (published, done) = std::sync::mpsc::sync_channel(64);
        (Some(published), Some((done, 0)))
    } else {
        (None, None)
    };
    let corners = world.tag_corners();
    let camera_params = params.camera;
    let image_params = params.image_params();
    let frames_dir = params.write_frames.clone();
    let write_every = u64::from(params.write_every.max(1));
    let rng = ChaCha8Rng::seed_from_u64(params.seed.wrapping_add(1));
    let thread = std::thread::Builder::new().name("sim-camera".into());
    let camera = thread.spawn(move || {
        // `up` runs the sim at real-time priority for its commands' sake; rendering is long
        // compute that must not starve the machine, so this thread runs as any other.
        if let Err(e) = hitl_sdk::leave_real_time() {
            tracing::warn!("the camera thread keeps the sim's real-time priority: {e}");
        }
        let render = Render {
            painter,
            corners,
            camera_params,
            image_params,
            frames_dir,
            write_every,
            rng,
            frames_failed: false,
        };
        render.serve(&exposed, image_out, published)
    });
    let camera = camera.map_err(|e| NodeError::operator(SimError::CameraThread(e)))?;
    let shutter = Shutter {
        views,
        lockstep: done,
        taken: 0,
        skipped: 0,
    };
    Ok((shutter, camera))
}

struct Render {
    painter: Painter,
    corners: [Vector3<f64>; 4],
    camera_params: crate::CameraParams,
    image_params: crate::ImageParams,
    frames_dir: Option<std::path::PathBuf>,
    write_every: u64,
    rng: ChaCha8Rng,
    frames_failed: bool,
}

impl Render {
    /// Until the sim drops its [`Shutter`].
    fn serve(
        mut self,
        exposed: &Receiver<View>,
        mut image_out: hitl_sdk::Output<Image>,
        published: Option<SyncSender<()>>,
    ) -> Result<(), NodeError> {
        let mut pixels = Vec::new();
        while let Ok(v) = exposed.recv() {
            let camera = Camera::posed(&self.camera_params, v.position, v.yaw);
            match &mut self.painter {
                Painter::Scene(scene) => scene.render(
                    &camera,
                    v.lighting,
                    &self.image_params,
                    &mut self.rng,
                    &mut pixels,
                ),
                Painter::Pyflyt(worker) => worker
                    .render(v.position.into(), v.yaw, &mut pixels)
                    .map_err(|e| NodeError::operator(SimError::Pyflyt(e)))?,
            }
            self.write_sample(image_out.next_seq(), &camera, &pixels, &v);
            image_out.send(Image {
                header: stamped(v.stamp_ns),
                width: camera.width,
                height: camera.height,
                encoding: ImageEncoding::Mono8,
                data: std::mem::take(&mut pixels).into(),
                // Begun by the SDK at the exposure's stamp; the sim's hop is the rendering.
                chain: Default::default(),
            })?;
            if let Some(published) = &published {
                // The loop waits for it only in flow time; gone means the sim is stopping.
                let _ = published.send(());
            }
        }
        Ok(())
    }

    fn write_sample(&mut self, seq: u64, camera: &Camera, pixels: &[u8], v: &View) {
        let Some(dir) = self
            .frames_dir
            .as_deref()
            .filter(|_| seq.is_multiple_of(self.write_every))
        else {
            return;
        };
        if let Err(e) = frames::write(dir, seq, camera, pixels, &v.position, v.yaw, &self.corners) {
            if !self.frames_failed {
                tracing::warn!("cannot write frames to {}: {e}", dir.display());
                self.frames_failed = true;
            }
        }
    }
}
