//! What stops the camera: each says what was tried and what to do.

/// A camera failure that ends the operator (a network stream is retried instead).
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    #[error("no camera at {device}: the device does not exist on this machine; check `ls /dev/video*` and the source param (v4l2:/dev/videoN)")]
    NoDevice { device: String },
    #[error("cannot open {camera}: {reason}; {hint}")]
    Open {
        camera: String,
        reason: String,
        hint: &'static str,
    },
    #[error("{camera} stopped giving frames: {reason}")]
    Read { camera: String, reason: String },
    #[error("no frame in a whole pass of {camera}: every one failed to decode; loop: true would only spin")]
    NoFrames { camera: String },
    #[error("the camera's reader thread ended unexpectedly")]
    ReaderGone,
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}
