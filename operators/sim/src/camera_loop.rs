//! The camera thread: renders each view the sim's loop hands it, publishes the frame, and writes
//! sample frames to disk when asked. The sim's own event loop is the camera's clock: its camera
//! timer steps the physics to the frame's instant and hands that view over, so a frame shows
//! the vehicle as it was when rendering began, with no second clock to align. A view that comes
//! while the thread is still rendering the last one is not queued but skipped (and counted by
//! the loop): a frame is either fresh or not rendered. With several PyFlyt camera processes each
//! has a thread, and a view goes to whichever waits: frames are drawn in turn, and one finished
//! after a later one is not published (a consumer never sees time go back).

use std::sync::{
    atomic::{AtomicBool, Ordering},
    mpsc::{Receiver, SyncSender, TrySendError},
    Arc, Mutex,
};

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
    shared: Arc<Shared>,
    pub taken: u64,
    pub skipped: u64,
}

impl Shutter {
    /// Hands `view` to the camera if it is waiting for one; else the frame is skipped. False
    /// once the camera thread has ended (it failed: its error is reported when it is joined).
    pub(crate) fn expose(&mut self, view: View) -> bool {
        if self.shared.failed.load(Ordering::Acquire) {
            return false;
        }
        match self.views.try_send(view) {
            Ok(()) => self.taken += 1,
            Err(TrySendError::Full(_)) => self.skipped += 1,
            Err(TrySendError::Disconnected(_)) => return false,
        }
        true
    }
}

pub(crate) type CameraThread = std::thread::JoinHandle<Result<(), NodeError>>;

/// What draws the frames.
pub(crate) enum Painter {
    /// The sim's own ray caster.
    Scene(Scene),
    /// pybullet, in the PyFlyt engine's camera processes (at least one).
    Pyflyt(Vec<CameraWorker>),
}

/// One camera thread's painter.
enum Brush {
    Scene(Scene),
    Pyflyt(CameraWorker),
}

/// What the camera threads share: the views handed over, and the output with the stamp of the
/// last frame it sent.
struct Shared {
    exposed: Mutex<Receiver<View>>,
    out: Mutex<(hitl_sdk::Output<Image>, u64)>,
    /// A camera thread ended with an error: the sim stops exposing (and lands), as with one.
    failed: AtomicBool,
}

/// Starts the camera threads, which render what the returned [`Shutter`] exposes.
pub(crate) fn spawn(
    params: &Params,
    world: &World,
    painter: Painter,
    image_out: hitl_sdk::Output<Image>,
) -> Result<(Shutter, Vec<CameraThread>), NodeError> {
    // A rendezvous: a view is handed over only to a camera waiting for one.
    let (views, exposed) = std::sync::mpsc::sync_channel(0);
    let shared = Arc::new(Shared {
        exposed: Mutex::new(exposed),
        out: Mutex::new((image_out, 0)),
        failed: AtomicBool::new(false),
    });
    let brushes: Vec<Brush> = match painter {
        Painter::Scene(scene) => vec![Brush::Scene(scene)],
        Painter::Pyflyt(workers) => workers.into_iter().map(Brush::Pyflyt).collect(),
    };
    let mut threads = Vec::with_capacity(brushes.len());
    for (i, brush) in brushes.into_iter().enumerate() {
        let render = Render {
            brush,
            corners: world.tag_corners(),
            camera_params: params.camera.clone(),
            image_params: params.image_params(),
            frames_dir: params.write_frames.clone(),
            write_every: u64::from(params.write_every.max(1)),
            rng: ChaCha8Rng::seed_from_u64(params.seed.wrapping_add(1 + i as u64)),
            frames_failed: false,
        };
        let shared = Arc::clone(&shared);
        let thread = std::thread::Builder::new().name(format!("sim-camera-{i}"));
        let camera = thread.spawn(move || {
            // `up` runs the sim at real-time priority for its commands' sake; rendering is long
            // compute that must not starve the machine, so this thread runs as any other.
            if let Err(e) = hitl_sdk::leave_real_time() {
                tracing::warn!("the camera thread keeps the sim's real-time priority: {e}");
            }
            let ended = render.serve(&shared);
            if ended.is_err() {
                shared.failed.store(true, Ordering::Release);
            }
            ended
        });
        threads.push(camera.map_err(|e| NodeError::operator(SimError::CameraThread(e)))?);
    }
    let shutter = Shutter {
        views,
        shared,
        taken: 0,
        skipped: 0,
    };
    Ok((shutter, threads))
}

struct Render {
    brush: Brush,
    corners: [Vector3<f64>; 4],
    camera_params: crate::CameraParams,
    image_params: crate::ImageParams,
    frames_dir: Option<std::path::PathBuf>,
    write_every: u64,
    rng: ChaCha8Rng,
    frames_failed: bool,
}

impl Render {
    /// Until the sim drops its [`Shutter`] (or another camera thread failed).
    fn serve(mut self, shared: &Shared) -> Result<(), NodeError> {
        let mut pixels = Vec::new();
        loop {
            // One thread waits on the rendezvous at a time; the others wait for it here.
            let view = match shared.exposed.lock() {
                Ok(exposed) => exposed.recv(),
                Err(_) => return Err(NodeError::operator(SimError::CameraPanicked)),
            };
            let Ok(v) = view else {
                return Ok(());
            };
            let camera = Camera::posed(&self.camera_params, v.position, v.yaw);
            match &mut self.brush {
                Brush::Scene(scene) => scene.render(
                    &camera,
                    v.lighting,
                    &self.image_params,
                    &mut self.rng,
                    &mut pixels,
                ),
                Brush::Pyflyt(worker) => worker
                    .render(v.position.into(), v.yaw, &mut pixels)
                    .map_err(|e| NodeError::operator(SimError::Pyflyt(e)))?,
            }
            let Ok(mut out) = shared.out.lock() else {
                return Err(NodeError::operator(SimError::CameraPanicked));
            };
            let (image_out, last_stamp) = &mut *out;
            if v.stamp_ns < *last_stamp {
                // Drawn in turn, and overtaken by a later frame: too old to publish.
                continue;
            }
            *last_stamp = v.stamp_ns;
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
        }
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
