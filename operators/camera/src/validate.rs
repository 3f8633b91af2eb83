//! Every rule of the camera's params, in one place: [`configure`] runs them for `hitl-flow
//! check` (which reports the field with its file and line) and again before `run`, which gets
//! the [`Config`] it made, so what passes the check is exactly what runs.

use std::{
    path::{Path, PathBuf},
    time::Duration,
};

use hitl_sdk::{consumer_wait_param, rate_param, timeout_param, ParamsError};

use crate::{frames, source::Source, Encoding, Params};

/// No camera or file this operator is for delivers frames faster.
const MAX_RATE_HZ: f64 = 1_000.0;
/// Frames larger than 8K on a side are no camera's.
const MAX_SIDE: u32 = 8192;
/// A directory with no `rate_hz` plays at a camera's usual rate, 30 frames a second.
pub(crate) const DIR_PERIOD: Duration = Duration::from_nanos(1_000_000_000 / 30);

/// What the operator runs with: its params, checked, and what they give.
#[derive(Debug)]
pub struct Config {
    pub(crate) params: Params,
    pub(crate) source: Source,
    /// Files and directories: the period they are paced at (`None`: a file's own timestamps).
    /// Devices and streams: the shortest time between two published frames.
    pub(crate) period: Option<Duration>,
    /// The size frames are published at, when the params name one.
    pub(crate) size: Option<(u32, u32)>,
    pub(crate) jpeg_quality: u8,
    pub(crate) open_timeout: Duration,
    pub(crate) read_timeout: Duration,
    pub(crate) wait: Duration,
    /// A directory's images, in the order they play.
    pub(crate) images: Vec<PathBuf>,
}

pub(crate) fn configure(params: Params, base: &Path) -> Result<Config, ParamsError> {
    let source =
        Source::parse(&params.source, base).map_err(|m| ParamsError::invalid("source", m))?;
    let period = match params.rate_hz {
        Some(hz) => Some(rate_param("rate_hz", hz, MAX_RATE_HZ)?),
        None if matches!(source, Source::Dir(_)) => Some(DIR_PERIOD),
        None => None,
    };
    let size = match (params.width, params.height) {
        (None, None) => None,
        (Some(w), Some(h)) => {
            side("width", w)?;
            side("height", h)?;
            Some((w, h))
        }
        (Some(_), None) => return Err(ParamsError::invalid("height", "give it with width".into())),
        (None, Some(_)) => return Err(ParamsError::invalid("width", "give it with height".into())),
    };
    let jpeg_quality = match params.jpeg_quality {
        Some(_) if params.encoding != Encoding::Jpeg => {
            return Err(ParamsError::invalid(
                "jpeg_quality",
                "applies to encoding: jpeg only".into(),
            ))
        }
        Some(q) if !(1..=100).contains(&q) => {
            return Err(ParamsError::invalid(
                "jpeg_quality",
                format!("must be in [1, 100], got {q}"),
            ))
        }
        Some(q) => q,
        None => crate::DEFAULT_JPEG_QUALITY,
    };
    if params.looped && !source.is_finite() {
        return Err(ParamsError::invalid(
            "loop",
            "applies to file: and dir: sources only (a device or stream never ends)".into(),
        ));
    }
    if params.rtsp_transport.is_some() && !source.is_network() {
        return Err(ParamsError::invalid(
            "rtsp_transport",
            "applies to rtsp:// sources only".into(),
        ));
    }
    // FFmpeg honours both timeouts; V4L2 and image files have none to give.
    let ffmpeg = matches!(source, Source::Rtsp(_) | Source::File(_));
    let timeout = |field: &str, value: Option<f64>, default: f64| match value {
        Some(_) if !ffmpeg => Err(ParamsError::invalid(
            field,
            "applies to rtsp:// and file: sources only (V4L2 and image files have no timeout)"
                .into(),
        )),
        value => timeout_param(field, value.unwrap_or(default)),
    };
    let open_timeout = timeout(
        "open_timeout_s",
        params.open_timeout_s,
        crate::DEFAULT_OPEN_TIMEOUT_S,
    )?;
    let read_timeout = timeout(
        "read_timeout_s",
        params.read_timeout_s,
        crate::DEFAULT_READ_TIMEOUT_S,
    )?;
    let wait = consumer_wait_param("wait_for_subscribers_s", params.wait_for_subscribers_s)?;
    let images = match &source {
        Source::File(path) if !path.is_file() => {
            return Err(ParamsError::invalid(
                "source",
                format!("video file {} does not exist", path.display()),
            ))
        }
        Source::Dir(path) => frames::list(path).map_err(|m| ParamsError::invalid("source", m))?,
        _ => Vec::new(),
    };
    Ok(Config {
        params,
        source,
        period,
        size,
        jpeg_quality,
        open_timeout,
        read_timeout,
        wait,
        images,
    })
}

fn side(field: &str, value: u32) -> Result<(), ParamsError> {
    if (1..=MAX_SIDE).contains(&value) {
        return Ok(());
    }
    Err(ParamsError::invalid(
        field,
        format!("must be in [1, {MAX_SIDE}] pixels, got {value}"),
    ))
}

/// A timeout in seconds: at least a millisecond, under a day.
#[cfg(test)]
mod tests {
    use hitl_sdk::parse_params;
    use serde_json::json;

    use super::*;

    fn check(params: serde_json::Value) -> Result<Config, ParamsError> {
        let dir = std::env::temp_dir().join(format!("hitl-camera-validate-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("clip.avi"), b"").unwrap();
        std::fs::write(dir.join("0001.png"), b"").unwrap();
        configure(parse_params(&params)?, &dir)
    }

    #[test]
    fn every_rule_names_its_param() {
        check(json!({ "source": "v4l2:/dev/video0", "width": 640, "height": 480, "rate_hz": 30 }))
            .unwrap();
        check(json!({ "source": "rtsp://127.0.0.1:8554/live", "rtsp_transport": "udp" })).unwrap();
        check(json!({ "source": "file:clip.avi", "loop": true })).unwrap();
        let dir =
            check(json!({ "source": "dir:.", "encoding": "jpeg", "jpeg_quality": 50 })).unwrap();
        assert_eq!(dir.images.len(), 1, "the png, not the avi");
        assert_eq!(dir.period, Some(DIR_PERIOD));
        for (params, path) in [
            (json!({ "source": "/dev/video0" }), "source"),
            (json!({ "source": "file:missing.avi" }), "source"),
            (json!({ "source": "dir:missing" }), "source"),
            (
                json!({ "source": "v4l2:/dev/video0", "rate_hz": 0 }),
                "rate_hz",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "rate_hz": 5000 }),
                "rate_hz",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "width": 640 }),
                "height",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "height": 480 }),
                "width",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "width": 0, "height": 480 }),
                "width",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "width": 640, "height": 9000 }),
                "height",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "jpeg_quality": 50 }),
                "jpeg_quality",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "encoding": "jpeg", "jpeg_quality": 0 }),
                "jpeg_quality",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "loop": true }),
                "loop",
            ),
            (
                json!({ "source": "file:clip.avi", "rtsp_transport": "udp" }),
                "rtsp_transport",
            ),
            (
                json!({ "source": "rtsp://h/x", "open_timeout_s": 0 }),
                "open_timeout_s",
            ),
            (
                json!({ "source": "rtsp://h/x", "read_timeout_s": -1 }),
                "read_timeout_s",
            ),
            (
                json!({ "source": "rtsp://h/x", "wait_for_subscribers_s": -1 }),
                "wait_for_subscribers_s",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "open_timeout_s": 3 }),
                "open_timeout_s",
            ),
            (
                json!({ "source": "dir:.", "read_timeout_s": 3 }),
                "read_timeout_s",
            ),
            (
                json!({ "source": "file:clip.avi", "rtsp_transport": "tcp" }),
                "rtsp_transport",
            ),
            (
                json!({ "source": "v4l2:/dev/video0", "jpeg_quality": 90 }),
                "jpeg_quality",
            ),
        ] {
            let error = check(params.clone()).unwrap_err();
            assert_eq!(error.path(), path, "{params}: {error}");
        }
    }

    #[test]
    fn unknown_keys_and_encodings_are_refused() {
        assert!(check(json!({ "source": "v4l2:/dev/video0", "fps": 30 })).is_err());
        assert!(check(json!({ "source": "v4l2:/dev/video0", "encoding": "bgr8" })).is_err());
    }
}
