//! `camera`: frames from a local camera (`v4l2:`), a network stream (`rtsp://`, the Anafi's
//! `rtsp://192.168.42.1/live`), a video file (`file:`) or a directory of images (`dir:`),
//! through OpenCV, published as [`Image`]s in `mono8`, `rgb8` or `jpeg`. Files are paced by
//! their own timestamps (OpenCV reads them as fast as it can); a stream that goes away is
//! retried and publishes nothing meanwhile, so the arbiter's staleness checks see the silence.
//! Wiring, params and failure lines: docs/devices/camera.md.

mod capture;
mod convert;
mod error;
mod frames;
mod pace;
mod reader;
mod run;
mod source;
mod validate;

use std::path::Path;

use hitl_schemas::Image;
use hitl_sdk::{Node, NodeError, Operator, Out, ParamsError, PortSpec, DEFAULT_CONSUMER_WAIT_S};
use schemars::JsonSchema;
use serde::Deserialize;

pub use error::CameraError;
pub use source::Source;
pub use validate::Config;

/// What the frames are published as.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// One byte per pixel, grey (what the AprilTag detector reads).
    #[default]
    Mono8,
    /// Three bytes per pixel, red first.
    Rgb8,
    /// A JPEG file per frame (`jpeg_quality`).
    Jpeg,
}

/// How RTSP carries the video.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum RtspTransport {
    /// Interleaved in the RTSP connection: no loss, passes NAT and firewalls.
    #[default]
    Tcp,
    /// RTP over UDP: lower latency on a clean link, frames lost on a lossy one.
    Udp,
}

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// `v4l2:/dev/video0`, `rtsp://HOST[:PORT]/PATH`, `file:VIDEO` or `dir:IMAGES` (paths
    /// relative to the dataflow file).
    pub source: String,
    /// Frames per second. A file: its own timestamps when absent, else this rate. A directory:
    /// 30 when absent. A device: asked of the device. A stream: the stream's own.
    #[serde(default)]
    pub rate_hz: Option<f64>,
    /// Width of the published frames (a device is asked for it; any other frame is scaled).
    #[serde(default)]
    pub width: Option<u32>,
    /// Height of the published frames, as `width`.
    #[serde(default)]
    pub height: Option<u32>,
    /// `mono8`, `rgb8` or `jpeg`.
    #[serde(default)]
    pub encoding: Encoding,
    /// JPEG quality, 1–100 (default 90), for `encoding: jpeg` only.
    #[serde(default)]
    pub jpeg_quality: Option<u8>,
    /// A file or directory starts over at its end instead of ending the operator.
    #[serde(default, rename = "loop")]
    pub looped: bool,
    /// `tcp` (default) or `udp`, for `rtsp://` sources only.
    #[serde(default)]
    pub rtsp_transport: Option<RtspTransport>,
    /// How long opening may take before it counts as failed (default 10; `rtsp://` and
    /// `file:` only: FFmpeg honours it, V4L2 and image files do not).
    #[serde(default)]
    pub open_timeout_s: Option<f64>,
    /// How long a stream may send no frame before it counts as lost (default 5; `rtsp://` and
    /// `file:` only, as `open_timeout_s`).
    #[serde(default)]
    pub read_timeout_s: Option<f64>,
    /// Wait at most this long for a subscriber before the first frame (0: do not wait), so a
    /// file loses none and a live source starts with someone watching.
    #[serde(default = "default_wait")]
    pub wait_for_subscribers_s: f64,
}

/// The defaults of the optional params, where they apply.
const DEFAULT_JPEG_QUALITY: u8 = 90;
const DEFAULT_OPEN_TIMEOUT_S: f64 = 10.0;
const DEFAULT_READ_TIMEOUT_S: f64 = 5.0;
fn default_wait() -> f64 {
    DEFAULT_CONSUMER_WAIT_S
}

pub struct Camera;

const IMAGE: Out<Image> = Out::new("image");

/// FFmpeg reads its RTSP options from this variable only (OpenCV 4.6 has no property for it).
const FFMPEG_OPTIONS: &str = "OPENCV_FFMPEG_CAPTURE_OPTIONS";
/// FFmpeg's own log level through OpenCV. FFmpeg prints a line per failed attempt ("Connection
/// refused" every retry); the operator says once what happens, so FFmpeg keeps only fatal ones.
const FFMPEG_LOGLEVEL: &str = "OPENCV_FFMPEG_LOGLEVEL";
/// `AV_LOG_FATAL`.
const AV_LOG_FATAL: &str = "8";

impl Operator for Camera {
    const KIND: &'static str = "camera";
    const SUMMARY: &'static str =
        "frames from a V4L2 camera, RTSP stream, video file or image directory (OpenCV)";
    type Params = Params;
    type Config = Config;

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![IMAGE.spec()]
    }

    /// Every rule of the params; a file or directory must exist (a device is looked for when
    /// the operator starts, on the machine it runs on).
    fn configure(params: Params, base: &Path) -> Result<Config, ParamsError> {
        validate::configure(params, base)
    }

    /// The RTSP transport is asked of FFmpeg through its options variable, always (OpenCV's
    /// own default, `prefer_tcp`, falls back to UDP where a server refuses TCP). FFmpeg's own
    /// lines are kept to fatal ones.
    fn process_env(params: &Params) -> Vec<(&'static str, String)> {
        let mut env = vec![(FFMPEG_LOGLEVEL, AV_LOG_FATAL.to_owned())];
        if params.source.trim_start().starts_with("rtsp") {
            let transport = match params.rtsp_transport.unwrap_or_default() {
                RtspTransport::Tcp => "tcp",
                RtspTransport::Udp => "udp",
            };
            env.push((FFMPEG_OPTIONS, format!("rtsp_transport;{transport}")));
        }
        env
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        run::run(node, config)
    }
}
