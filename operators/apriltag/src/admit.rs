//! Which images the detector is given, and their pixels as grey. A peer can send any
//! well-typed `Image`; the C library crashes on some (a side under 4 pixels once decimated, a
//! blur kernel wider than the image, a side of 32768 or more), so every image is checked
//! against the detector's settings before its pixels are copied into the detector's buffer.

use hitl_schemas::{Image, ImageEncoding};

use crate::{error::RefusedImage, Params};

/// The smallest image side taken whatever the settings: a tag36h11 needs 10 pixels across to
/// be read.
pub const MIN_SIDE: usize = 8;
/// The smallest side of the image quads are found on (after decimation): the C library's
/// threshold works in 4-pixel tiles, and AddressSanitizer shows it reading out of bounds on
/// anything narrower or shorter (every size from 1×1 to 24×24, at decimation 1, 1.5 and 2 and
/// with blur; a fork per size).
const MIN_QUAD_SIDE: usize = 4;
/// `threshold` in `apriltag_quad_thresh.c` asserts each side is under 32768.
pub const MAX_SIDE: usize = 32767;
/// 64 Mpx (an 8192×8192 frame): one frame's copy stays at 64 MiB.
pub const MAX_PIXELS: usize = 1 << 26;

/// The image sizes and encodings the detector, as configured, can be given.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Admission {
    min_side: usize,
}

impl Admission {
    pub(crate) fn new(params: &Params) -> Self {
        let needed = MIN_QUAD_SIDE.max(blur_kernel_px(params.quad_sigma));
        // The quad image's side grows with the image's: the first side that is enough.
        let min_side = (1..=MAX_SIDE)
            .find(|&side| quad_side(side, params.quad_decimate) >= needed)
            .unwrap_or(MAX_SIDE)
            .max(MIN_SIDE);
        Admission { min_side }
    }

    /// The image's width and height if the detector can take it, or why not.
    pub(crate) fn check(&self, image: &Image) -> Result<(usize, usize), RefusedImage> {
        let (width, height) = (image.width, image.height);
        let (w, h) = (width as usize, height as usize);
        if w > MAX_SIDE || h > MAX_SIDE || w.saturating_mul(h) > MAX_PIXELS {
            return Err(RefusedImage::TooLarge { width, height });
        }
        if w < self.min_side || h < self.min_side {
            return Err(RefusedImage::TooSmall {
                width,
                height,
                min_side: self.min_side,
            });
        }
        let channels = match image.encoding {
            ImageEncoding::Mono8 => 1,
            ImageEncoding::Rgb8 => 3,
            encoding @ ImageEncoding::Jpeg => return Err(RefusedImage::Compressed { encoding }),
        };
        let expected = w * h * channels;
        if image.data.len() != expected {
            return Err(RefusedImage::DataLength {
                width,
                height,
                encoding: image.encoding,
                expected,
                got: image.data.len(),
            });
        }
        Ok((w, h))
    }
}

/// Copies an admitted image's pixels into the detector's grey `buffer` (rows `stride` apart).
pub(crate) fn copy_grey(image: &Image, width: usize, buffer: &mut [u8], stride: usize) {
    let rows = buffer.chunks_mut(stride);
    if image.encoding == ImageEncoding::Rgb8 {
        for (row, pixels) in rows.zip(image.data.chunks_exact(width * 3)) {
            for (grey, rgb) in row.iter_mut().zip(pixels.chunks_exact(3)) {
                // ITU-R BT.601 luma in fixed point (at most 255·256, so the shift fits a u8).
                let luma =
                    u32::from(rgb[0]) * 77 + u32::from(rgb[1]) * 150 + u32::from(rgb[2]) * 29;
                *grey = u8::try_from(luma >> 8).unwrap_or(u8::MAX);
            }
        }
    } else {
        for (row, pixels) in rows.zip(image.data.chunks_exact(width)) {
            if let Some(row) = row.get_mut(..width) {
                row.copy_from_slice(pixels);
            }
        }
    }
}

/// The side of the image quads are found on, as `image_u8_decimate` makes it.
fn quad_side(side: usize, decimate: f32) -> usize {
    if decimate == 1.5 {
        side / 3 * 2
    } else if decimate > 1.0 {
        // The C library decimates by the whole part (the params allow only whole numbers).
        let factor = (decimate as usize).max(1);
        1 + side.saturating_sub(1) / factor
    } else {
        side
    }
}

/// The width of the C library's blur (or sharpening) kernel for `sigma`, 0 for none: as
/// `apriltag_detector_detect` computes it, 4σ truncated and made odd.
fn blur_kernel_px(sigma: f32) -> usize {
    let kernel = (4.0 * sigma.abs()) as usize;
    let kernel = kernel | 1;
    if kernel > 1 {
        kernel
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn admission(quad_decimate: f32, quad_sigma: f32) -> usize {
        Admission::new(&Params {
            quad_decimate,
            quad_sigma,
            ..Params::default()
        })
        .min_side
    }

    #[test]
    fn the_smallest_side_keeps_the_quad_image_four_pixels_and_wider_than_the_blur() {
        assert_eq!(admission(1.0, 0.0), 8);
        assert_eq!(admission(2.0, 0.0), 8, "8 decimates to 4");
        assert_eq!(admission(1.5, 0.0), 8, "8 → 8/3·2 = 4");
        assert_eq!(admission(4.0, 0.0), 13, "13 → 1 + 12/4 = 4");
        assert_eq!(admission(16.0, 0.0), 49);
        // σ 3: 4σ = 12, made odd 13, on a full-resolution image.
        assert_eq!(admission(1.0, 3.0), 13);
        assert_eq!(admission(1.0, -3.0), 13, "sharpening uses the same kernel");
        assert_eq!(admission(2.0, 10.0), 81, "41 px kernel at half resolution");
        assert_eq!(blur_kernel_px(0.4), 0, "4σ under 2: no blur");
        assert_eq!(blur_kernel_px(0.5), 3);
    }
}
