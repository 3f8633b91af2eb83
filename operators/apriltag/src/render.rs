//! Tags drawn by the AprilTag C library itself (`apriltag_to_image`), placed on a white canvas:
//! ground truth for tests and benchmarks, independent of any renderer of ours.

use hitl_schemas::{Header, Image, ImageEncoding};

/// A tag36h11 tag `id`, its cells `scale` pixels wide (white border cell included), with its
/// top-left at (`left`, `top`) on a white `width`×`height` mono8 image. Also returns the side of
/// the rendering in cells (10 for tag36h11: 8 black-bordered cells plus a white border).
/// Parts outside the canvas are cut off.
pub fn tag36h11_on_canvas(
    id: i32,
    scale: usize,
    left: usize,
    top: usize,
    width: usize,
    height: usize,
) -> (Image, usize) {
    let (pattern, cells) = tag36h11_cells(id);
    let mut canvas = vec![255u8; width * height];
    for y in 0..cells * scale {
        for x in 0..cells * scale {
            if let Some(pixel) = canvas
                .get_mut((top + y) * width + left + x)
                .filter(|_| left + x < width)
            {
                *pixel = pattern[(y / scale) * cells + x / scale];
            }
        }
    }
    let image = Image {
        header: Header {
            seq: 0,
            stamp_ns: 0,
        },
        width: u32::try_from(width).unwrap_or(u32::MAX),
        height: u32::try_from(height).unwrap_or(u32::MAX),
        encoding: ImageEncoding::Mono8,
        sent_ns: 0,
        data: canvas.into(),
    };
    (image, cells)
}

/// The tag's cells, row-major, one byte each (0 black, 255 white), and the side in cells.
fn tag36h11_cells(id: i32) -> (Vec<u8>, usize) {
    use apriltag::families::ApriltagFamily;
    let family = apriltag::Family::tag_36h11().into_raw();
    #[expect(unsafe_code, reason = "calling the C library's tag renderer")]
    // SAFETY: `family` is a valid family (leaked on purpose: a few hundred bytes for ground
    // truth); the image it returns is read within width×height through its stride, then
    // destroyed exactly once.
    unsafe {
        let image = apriltag_sys::apriltag_to_image(family, id);
        let (w, h, stride) = (
            (*image).width as usize,
            (*image).height as usize,
            (*image).stride as usize,
        );
        let cells = (0..h)
            .flat_map(|y| (0..w).map(move |x| y * stride + x))
            .map(|i| *(*image).buf.add(i))
            .collect();
        apriltag_sys::image_u8_destroy(image);
        (cells, w)
    }
}
