//! The operator's extraction against tags rendered by the AprilTag C library itself
//! (`apriltag_to_image`): corners where the rendering put them, features normalised, "not
//! visible" on an empty image, clear errors on malformed images.

#![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

use apriltag::families::ApriltagFamily;
use hitl_op_apriltag::{Extractor, Params, TagFamily};
use hitl_schemas::{Header, Image, ImageEncoding};

const WIDTH: usize = 640;
const HEIGHT: usize = 480;
const SCALE: usize = 24;

/// tag36h11 `id` as the C library renders it (white border included), scaled by SCALE, on a
/// white 640×480 canvas with its top-left at (left, top).
fn rendered_tag(id: i32, left: usize, top: usize) -> (Image, usize) {
    let family = apriltag::Family::tag_36h11().into_raw();
    #[expect(
        unsafe_code,
        reason = "the C library's own tag renderer, for ground truth"
    )]
    // SAFETY: `family` is a valid family; the returned image is read within its bounds and
    // destroyed once.
    let (pattern, size) = unsafe {
        let image = apriltag_sys::apriltag_to_image(family, id);
        let (w, h, stride) = (
            (*image).width as usize,
            (*image).height as usize,
            (*image).stride as usize,
        );
        let pixels: Vec<u8> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (y, x)))
            .map(|(y, x)| *(*image).buf.add(y * stride + x))
            .collect();
        apriltag_sys::image_u8_destroy(image);
        (pixels, w)
    };
    let mut canvas = vec![255u8; WIDTH * HEIGHT];
    for y in 0..size * SCALE {
        for x in 0..size * SCALE {
            canvas[(top + y) * WIDTH + left + x] = pattern[(y / SCALE) * size + x / SCALE];
        }
    }
    let image = Image {
        header: Header {
            seq: 7,
            stamp_ns: 42,
        },
        width: WIDTH as u32,
        height: HEIGHT as u32,
        encoding: ImageEncoding::Mono8,
        data: canvas.into(),
    };
    (image, size)
}

fn extractor() -> Extractor {
    Extractor::new(&Params {
        decimate: 1.0,
        ..Params::default()
    })
    .unwrap()
}

#[test]
fn finds_the_rendered_tag_with_its_corners_where_they_were_drawn() {
    let (left, top) = (170, 90);
    let (image, size) = rendered_tag(3, left, top);
    let (detections, features) = extractor().extract(&image).unwrap();
    assert_eq!(detections.detections.len(), 1, "{detections:?}");
    let tag = &detections.detections[0];
    assert_eq!((tag.id, tag.family.as_str()), (3, "tag36h11"));
    assert_eq!(
        (detections.image_seq, detections.header.stamp_ns),
        (7, 42),
        "stamped as the image"
    );
    // The black square spans the rendering minus its one-cell white border.
    let (lo_x, hi_x) = ((left + SCALE) as f64, (left + (size - 1) * SCALE) as f64);
    let (lo_y, hi_y) = ((top + SCALE) as f64, (top + (size - 1) * SCALE) as f64);
    for [x, y] in tag.corners_px {
        // Measured: within 0.22 px of the drawn edges (decimate 1, refine on).
        let near = |v: f64, a: f64, b: f64| (v - a).abs() < 0.5 || (v - b).abs() < 0.5;
        assert!(
            near(x, lo_x, hi_x) && near(y, lo_y, hi_y),
            "corner ({x}, {y}) not at the drawn square {:?}",
            tag.corners_px
        );
    }
    assert!(features.valid);
    assert_eq!(features.values.len(), 9);
    assert_eq!(features.names.len(), 9);
    assert!(features.values[..8].iter().all(|v| (0.0..=1.0).contains(v)));
    let side = (hi_x - lo_x) as f32;
    let expected_area = side * side / (WIDTH * HEIGHT) as f32;
    assert!(
        (features.values[8] - expected_area).abs() < 0.01 * expected_area,
        "{} vs {expected_area}",
        features.values[8]
    );
}

#[test]
fn no_tag_gives_invalid_zero_features_not_silence() {
    let (mut image, _) = rendered_tag(3, 0, 0);
    image.data = vec![255u8; WIDTH * HEIGHT].into();
    let (detections, features) = extractor().extract(&image).unwrap();
    assert!(detections.detections.is_empty());
    assert!(!features.valid);
    assert_eq!(features.values, vec![0.0; 9]);
}

#[test]
fn target_id_selects_which_tag_the_features_describe() {
    let (image, _) = rendered_tag(5, 100, 100);
    let mut other = Extractor::new(&Params {
        decimate: 1.0,
        target_id: Some(9),
        ..Params::default()
    })
    .unwrap();
    let (detections, features) = other.extract(&image).unwrap();
    assert_eq!(detections.detections.len(), 1);
    assert!(!features.valid, "tag 5 is not the target 9");
}

#[test]
fn malformed_images_are_errors_not_panics() {
    let (mut image, _) = rendered_tag(3, 0, 0);
    image.data = vec![0u8; 100].into();
    assert!(extractor()
        .extract(&image)
        .unwrap_err()
        .contains("needs 307200 bytes, got 100"));
    image.encoding = ImageEncoding::Jpeg;
    assert!(extractor().extract(&image).unwrap_err().contains("jpeg"));
    let _ = TagFamily::Tag36h11.name();
}
