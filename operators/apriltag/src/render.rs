//! Tags drawn by the AprilTag C library itself (`apriltag_to_image`, through hitl-tag-pattern),
//! placed on a white canvas: ground truth for tests and benchmarks, independent of any renderer
//! of ours.

use hitl_schemas::{Header, Image, ImageEncoding};

/// A tag36h11 tag `id`, its cells `scale` pixels wide (white border cell included), with its
/// top-left at (`left`, `top`) on a white `width`×`height` mono8 image. Also returns the side of
/// the rendering in cells (10 for tag36h11: 8 black-bordered cells plus a white border).
/// Parts outside the canvas are cut off. An `id` that is not a tag36h11 id (outside 0..=586)
/// draws nothing: a white canvas and a side of 0.
pub fn tag36h11_on_canvas(
    id: i32,
    scale: usize,
    left: usize,
    top: usize,
    width: usize,
    height: usize,
) -> (Image, usize) {
    let (pattern, cells) = u32::try_from(id)
        .ok()
        .and_then(hitl_tag_pattern::tag36h11)
        .map_or((Vec::new(), 0), |tag| (tag.bytes, tag.side));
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
            ..Default::default()
        },
        width: u32::try_from(width).unwrap_or(u32::MAX),
        height: u32::try_from(height).unwrap_or(u32::MAX),
        encoding: ImageEncoding::Mono8,
        data: canvas.into(),
        chain: Default::default(),
    };
    (image, cells)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_id_outside_tag36h11_draws_nothing() {
        for id in [-1, 587, i32::MAX] {
            let (image, cells) = tag36h11_on_canvas(id, 2, 1, 1, 30, 20);
            assert_eq!(cells, 0, "id {id}");
            assert!(image.data.iter().all(|&v| v == 255), "id {id}");
            assert_eq!((image.width, image.height, image.data.len()), (30, 20, 600));
        }
    }
}
