//! Opening a source and reading its frames through OpenCV. One job: turn a [`Source`] into a
//! sequence of BGR (or grey) frames with their grab time; what they become is `convert`'s.

use std::path::PathBuf;

use hitl_sdk::now_ns;
use opencv::{
    core::{Mat, Vector},
    imgcodecs,
    prelude::*,
    videoio::{self, VideoCapture},
};

use crate::{source::Source, CameraError, Config, Encoding};

/// One frame as read: pixels, when it was grabbed, and where a file is in its own time.
pub(crate) struct Grabbed {
    pub mat: Mat,
    pub grab_ns: u64,
    /// A video file's position at this frame (`CAP_PROP_POS_MSEC`), milliseconds.
    pub media_ms: Option<f64>,
}

/// What reading one more frame gave.
pub(crate) enum Next {
    Frame(Grabbed),
    /// A file or directory is done.
    End,
    /// This frame is unusable (an image that does not decode); the next may be fine.
    Skip(String),
}

pub(crate) enum Capture {
    Video {
        capture: VideoCapture,
        /// Files report their position; devices and streams their own clock, unused.
        file: bool,
    },
    Dir {
        images: Vec<PathBuf>,
        next: usize,
        flags: i32,
    },
}

impl Capture {
    /// Opens the source: a local one that is not there is an error to exit on; a stream's
    /// failure is the caller's to retry.
    pub fn open(config: &Config) -> Result<Capture, CameraError> {
        match &config.source {
            Source::Device(path) => {
                if !path.exists() {
                    return Err(CameraError::NoDevice {
                        device: path.display().to_string(),
                    });
                }
                let capture = VideoCapture::from_file(path, videoio::CAP_V4L2)?;
                let capture = opened(
                    capture,
                    &config.source,
                    "is another program using it, and may this user read it (group video)?",
                )?;
                ask_device(capture, config)
            }
            Source::Rtsp(url) => {
                let capture = VideoCapture::from_file_with_params(
                    url,
                    videoio::CAP_FFMPEG,
                    &timeouts(config),
                )?;
                opened(
                    capture,
                    &config.source,
                    "is the stream served, and is the URL's path right?",
                )
            }
            Source::File(path) => {
                let capture = VideoCapture::from_file_with_params(
                    path,
                    videoio::CAP_FFMPEG,
                    &timeouts(config),
                )?;
                opened(
                    capture,
                    &config.source,
                    "is it a video OpenCV's FFmpeg reads (avi, mp4, mkv, mov)?",
                )
            }
            Source::Dir(_) => Ok(Capture::Dir {
                images: config.images.clone(),
                next: 0,
                flags: match config.params.encoding {
                    Encoding::Mono8 => imgcodecs::IMREAD_GRAYSCALE,
                    Encoding::Rgb8 | Encoding::Jpeg => imgcodecs::IMREAD_COLOR,
                },
            }),
        }
    }

    /// Reads the next frame.
    pub fn next(&mut self) -> Result<Next, CameraError> {
        match self {
            Capture::Video { capture, file } => {
                let mut mat = Mat::default();
                let got = capture.read(&mut mat)?;
                let grab_ns = now_ns();
                if !got {
                    return Ok(Next::End);
                }
                if mat.empty() {
                    return Ok(Next::Skip("an empty frame".into()));
                }
                let media_ms = if *file {
                    Some(capture.get(videoio::CAP_PROP_POS_MSEC)?)
                } else {
                    None
                };
                Ok(Next::Frame(Grabbed {
                    mat,
                    grab_ns,
                    media_ms,
                }))
            }
            Capture::Dir {
                images,
                next,
                flags,
            } => {
                let Some(path) = images.get(*next) else {
                    return Ok(Next::End);
                };
                *next += 1;
                // OpenCV refuses some files with an exception (a header claiming more pixels
                // than OPENCV_IO_MAX_IMAGE_PIXELS) and others with an empty image: both are one
                // bad file, not the end of the directory.
                let mat = match imgcodecs::imread(path, *flags) {
                    Ok(mat) if !mat.empty() => mat,
                    Ok(_) => return Ok(Next::Skip(format!("{} does not decode", path.display()))),
                    Err(e) => {
                        return Ok(Next::Skip(format!(
                            "{} does not decode ({})",
                            path.display(),
                            e.message
                        )))
                    }
                };
                let grab_ns = now_ns();
                Ok(Next::Frame(Grabbed {
                    mat,
                    grab_ns,
                    media_ms: None,
                }))
            }
        }
    }
}

/// The open and read timeouts, which OpenCV's FFmpeg backend takes as open params.
fn timeouts(config: &Config) -> Vector<i32> {
    let ms = |d: std::time::Duration| i32::try_from(d.as_millis()).unwrap_or(i32::MAX);
    Vector::from_slice(&[
        videoio::CAP_PROP_OPEN_TIMEOUT_MSEC,
        ms(config.open_timeout),
        videoio::CAP_PROP_READ_TIMEOUT_MSEC,
        ms(config.read_timeout),
    ])
}

fn opened(
    capture: VideoCapture,
    source: &Source,
    hint: &'static str,
) -> Result<Capture, CameraError> {
    if capture.is_opened()? {
        return Ok(Capture::Video {
            capture,
            file: matches!(source, Source::File(_)),
        });
    }
    Err(CameraError::Open {
        camera: source.to_string(),
        reason: "OpenCV could not open it".into(),
        hint,
    })
}

/// Asks a device for the params' size and rate, and logs what it grants (a frame of another
/// size is scaled; frames faster than `rate_hz` are thinned).
fn ask_device(capture: Capture, config: &Config) -> Result<Capture, CameraError> {
    let Capture::Video { mut capture, file } = capture else {
        return Ok(capture);
    };
    if let Some((width, height)) = config.size {
        capture.set(videoio::CAP_PROP_FRAME_WIDTH, f64::from(width))?;
        capture.set(videoio::CAP_PROP_FRAME_HEIGHT, f64::from(height))?;
    }
    if let Some(hz) = config.params.rate_hz {
        // V4L2 takes whole frames per second (OpenCV rounds): ask for the nearest above.
        capture.set(videoio::CAP_PROP_FPS, hz.ceil().max(1.0))?;
    }
    let fourcc = capture.get(videoio::CAP_PROP_FOURCC)? as u32;
    let fourcc: String = fourcc
        .to_le_bytes()
        .iter()
        .map(|&b| if b.is_ascii_graphic() { b as char } else { '?' })
        .collect();
    tracing::info!(
        "{}: the device gives {}×{} {fourcc} at {} fps",
        config.source,
        capture.get(videoio::CAP_PROP_FRAME_WIDTH)?,
        capture.get(videoio::CAP_PROP_FRAME_HEIGHT)?,
        capture.get(videoio::CAP_PROP_FPS)?
    );
    Ok(Capture::Video { capture, file })
}
