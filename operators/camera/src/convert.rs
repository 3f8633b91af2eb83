//! A grabbed frame (OpenCV's BGR, BGRA or grey, 8 bits) into what the flow reads: scaled to
//! the params' size, then `mono8`, `rgb8` or a JPEG file.

use hitl_schemas::{Image, ImageEncoding, Message};
use opencv::{
    core::{self, Mat, Size, Vector},
    imgcodecs, imgproc,
    prelude::*,
};

use crate::Encoding;

/// A frame ready to publish.
#[derive(Debug, PartialEq, Eq)]
pub(crate) struct Pixels {
    pub width: u32,
    pub height: u32,
    pub encoding: ImageEncoding,
    pub data: Vec<u8>,
}

/// Why a frame cannot be published (the operator counts it and goes on).
#[derive(Debug, thiserror::Error)]
pub(crate) enum ConvertError {
    #[error("frames of {channels} channels are not read (grey, BGR or BGRA only)")]
    Channels { channels: i32 },
    #[error("frames of OpenCV depth {depth} are not read (8 bits per channel only)")]
    Depth { depth: i32 },
    #[error("a {width}×{height} frame is larger than an image message may be (256 MiB); set width and height")]
    TooLarge { width: u32, height: u32 },
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
}

pub(crate) fn convert(
    frame: &Mat,
    size: Option<(u32, u32)>,
    encoding: Encoding,
    jpeg_quality: u8,
) -> Result<Pixels, ConvertError> {
    if frame.depth() != core::CV_8U {
        return Err(ConvertError::Depth {
            depth: frame.depth(),
        });
    }
    let channels = frame.channels();
    if !matches!(channels, 1 | 3 | 4) {
        return Err(ConvertError::Channels { channels });
    }
    let scaled;
    let frame = match size {
        Some((w, h)) if (frame.cols(), frame.rows()) != (w as i32, h as i32) => {
            let mut out = Mat::default();
            let shrink = (w as i32) < frame.cols();
            let interpolation = if shrink {
                imgproc::INTER_AREA
            } else {
                imgproc::INTER_LINEAR
            };
            imgproc::resize(
                frame,
                &mut out,
                Size::new(w as i32, h as i32),
                0.0,
                0.0,
                interpolation,
            )?;
            scaled = out;
            &scaled
        }
        _ => frame,
    };
    let (width, height) = (frame.cols() as u32, frame.rows() as u32);
    // What the flow can carry: a frame too large for one `Image` is refused here, once,
    // rather than by the send.
    let out_channels = if encoding == Encoding::Rgb8 { 3 } else { 1 };
    let bytes = u64::from(width) * u64::from(height) * out_channels;
    if bytes > <Image as Message>::MAX_BYTES as u64 {
        return Err(ConvertError::TooLarge { width, height });
    }
    let (encoding, data) = match encoding {
        Encoding::Mono8 => {
            let code = match channels {
                1 => None,
                3 => Some(imgproc::COLOR_BGR2GRAY),
                _ => Some(imgproc::COLOR_BGRA2GRAY),
            };
            (ImageEncoding::Mono8, pixels(frame, code)?)
        }
        Encoding::Rgb8 => {
            let code = match channels {
                1 => imgproc::COLOR_GRAY2RGB,
                3 => imgproc::COLOR_BGR2RGB,
                _ => imgproc::COLOR_BGRA2RGB,
            };
            (ImageEncoding::Rgb8, pixels(frame, Some(code))?)
        }
        Encoding::Jpeg => {
            let mut file = Vector::<u8>::new();
            let params =
                Vector::from_slice(&[imgcodecs::IMWRITE_JPEG_QUALITY, i32::from(jpeg_quality)]);
            imgcodecs::imencode(".jpg", frame, &mut file, &params)?;
            (ImageEncoding::Jpeg, file.to_vec())
        }
    };
    Ok(Pixels {
        width,
        height,
        encoding,
        data,
    })
}

/// The frame's bytes, row after row, after an optional colour conversion.
fn pixels(frame: &Mat, code: Option<i32>) -> Result<Vec<u8>, ConvertError> {
    let converted;
    let frame = match code {
        Some(code) => {
            let mut out = Mat::default();
            imgproc::cvt_color_def(frame, &mut out, code)?;
            converted = out;
            &converted
        }
        None => frame,
    };
    if frame.is_continuous() {
        return Ok(frame.data_bytes()?.to_vec());
    }
    // A region of a larger frame: copy it out whole first.
    Ok(frame.try_clone()?.data_bytes()?.to_vec())
}

#[cfg(test)]
mod tests {
    use opencv::core::{Scalar, CV_16UC1, CV_8UC2, CV_8UC3};

    use super::*;

    fn bgr(width: i32, height: i32, bgr: (f64, f64, f64)) -> Mat {
        Mat::new_rows_cols_with_default(
            height,
            width,
            CV_8UC3,
            Scalar::new(bgr.0, bgr.1, bgr.2, 0.0),
        )
        .unwrap()
    }

    #[test]
    fn bgr_becomes_rgb_and_grey() {
        // Pure blue in OpenCV's order.
        let frame = bgr(4, 2, (255.0, 0.0, 0.0));
        let rgb = convert(&frame, None, Encoding::Rgb8, 90).unwrap();
        assert_eq!(
            (rgb.width, rgb.height, rgb.encoding),
            (4, 2, ImageEncoding::Rgb8)
        );
        assert_eq!(&rgb.data[..3], &[0, 0, 255]);
        assert_eq!(rgb.data.len(), 4 * 2 * 3);
        let grey = convert(&frame, None, Encoding::Mono8, 90).unwrap();
        assert_eq!(grey.data.len(), 8);
        // ITU-R 601: 0.114 of blue.
        assert_eq!(grey.data[0], 29);
    }

    #[test]
    fn frames_are_scaled_to_the_params_size() {
        let frame = bgr(64, 48, (10.0, 10.0, 10.0));
        let small = convert(&frame, Some((32, 24)), Encoding::Mono8, 90).unwrap();
        assert_eq!(
            (small.width, small.height, small.data.len()),
            (32, 24, 32 * 24)
        );
        assert!(small.data.iter().all(|&v| v == 10));
    }

    #[test]
    fn jpeg_is_a_jpeg_file() {
        let frame = bgr(16, 16, (0.0, 128.0, 0.0));
        let jpeg = convert(&frame, None, Encoding::Jpeg, 80).unwrap();
        assert_eq!(jpeg.encoding, ImageEncoding::Jpeg);
        assert_eq!(&jpeg.data[..3], &[0xFF, 0xD8, 0xFF], "SOI marker");
        let back =
            imgcodecs::imdecode(&Vector::from_slice(&jpeg.data), imgcodecs::IMREAD_COLOR).unwrap();
        assert_eq!((back.cols(), back.rows()), (16, 16));
    }

    #[test]
    fn odd_frames_are_refused_not_panicked_on() {
        let two = Mat::new_rows_cols_with_default(2, 2, CV_8UC2, Scalar::all(0.0)).unwrap();
        assert!(matches!(
            convert(&two, None, Encoding::Mono8, 90),
            Err(ConvertError::Channels { channels: 2 })
        ));
        let deep = Mat::new_rows_cols_with_default(2, 2, CV_16UC1, Scalar::all(0.0)).unwrap();
        assert!(matches!(
            convert(&deep, None, Encoding::Mono8, 90),
            Err(ConvertError::Depth { .. })
        ));
    }
}
