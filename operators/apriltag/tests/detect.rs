//! The operator's extraction against tags rendered by the AprilTag C library itself
//! (`apriltag_to_image`): corners where the rendering put them, features normalised, "not
//! visible" on an empty image, typed refusals of malformed images.

#![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

use hitl_op_apriltag::{render, AprilTagError, Extractor, Params, RefusedImage};
use hitl_schemas::{Header, Image, ImageEncoding};

const WIDTH: usize = 640;
const HEIGHT: usize = 480;
const SCALE: usize = 24;

/// tag36h11 `id` as the C library renders it, on a white 640×480 canvas at (left, top).
fn rendered_tag(id: i32, left: usize, top: usize) -> (Image, usize) {
    let (mut image, cells) = render::tag36h11_on_canvas(id, SCALE, left, top, WIDTH, HEIGHT);
    image.header = Header {
        seq: 7,
        stamp_ns: 42,
        ..Default::default()
    };
    (image, cells)
}

fn extractor() -> Extractor {
    Extractor::new(&Params {
        quad_decimate: 1.0,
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
        quad_decimate: 1.0,
        target_id: Some(9),
        ..Params::default()
    })
    .unwrap();
    let (detections, features) = other.extract(&image).unwrap();
    assert_eq!(detections.detections.len(), 1);
    assert!(!features.valid, "tag 5 is not the target 9");
}

#[test]
fn malformed_images_are_refused_with_the_reason() {
    let (mut image, _) = rendered_tag(3, 0, 0);
    image.data = vec![0u8; 100].into();
    let refused = extractor().extract(&image).unwrap_err();
    assert!(
        matches!(
            refused,
            AprilTagError::Refused(RefusedImage::DataLength {
                expected: 307_200,
                got: 100,
                ..
            })
        ),
        "{refused:?}"
    );
    assert!(refused.to_string().contains("needs 307200 bytes, got 100"));
    image.encoding = ImageEncoding::Jpeg;
    let refused = extractor().extract(&image).unwrap_err();
    assert!(
        refused.to_string().contains("jpeg images are not decoded"),
        "{refused}"
    );
}

/// Well-formed but absurd images from any peer: empty (0×N, N×0, 0×0), tiny, one row or one
/// column, in both encodings, with random pixels — an error or no tag, never a crash (the C
/// library itself segfaults on images under 3 rows), and the features stay finite.
/// `PROBE=WxH` runs one size alone (a crash takes the whole test process down).
#[test]
fn tiny_and_empty_images_never_panic() {
    let mut extractor = extractor();
    let mut seed = 0x9e37_79b9_u32;
    let only: Option<(usize, usize)> = std::env::var("PROBE").ok().and_then(|v| {
        let (w, h) = v.split_once('x')?;
        Some((w.parse().ok()?, h.parse().ok()?))
    });
    let sizes = vec![
        (0, 0),
        (0, 480),
        (640, 0),
        (1, 1),
        (2, 2),
        (3, 1),
        (1, 3),
        (7, 5),
        (8, 8),
        (16, 16),
        (640, 2),
        (3, 2),
        (640, 1),
        (1, 480),
    ];
    for (width, height) in only.map_or(sizes, |size| vec![size]) {
        for encoding in [ImageEncoding::Mono8, ImageEncoding::Rgb8] {
            let bytes = width
                * height
                * if encoding == ImageEncoding::Rgb8 {
                    3
                } else {
                    1
                };
            let data: Vec<u8> = (0..bytes)
                .map(|_| {
                    seed ^= seed << 13;
                    seed ^= seed >> 17;
                    seed ^= seed << 5;
                    seed as u8
                })
                .collect();
            let image = Image {
                width: width as u32,
                height: height as u32,
                encoding,
                data: data.into(),
                ..Image::default()
            };
            match extractor.extract(&image) {
                Ok((_, features)) => assert!(
                    features.values.iter().all(|v| v.is_finite()),
                    "{width}×{height} {encoding:?}: {features:?}"
                ),
                Err(why) if width < 8 || height < 8 => assert!(
                    matches!(why, AprilTagError::Refused(RefusedImage::TooSmall { .. })),
                    "{why}"
                ),
                Err(_) => {}
            }
        }
    }
}

#[test]
fn rgb8_images_are_detected_like_mono8() {
    let (mono, _) = rendered_tag(3, 170, 90);
    let rgb = Image {
        encoding: ImageEncoding::Rgb8,
        data: mono
            .data
            .iter()
            .flat_map(|&v| [v, v, v])
            .collect::<Vec<u8>>()
            .into(),
        ..mono.clone()
    };
    let (from_mono, _) = extractor().extract(&mono).unwrap();
    let (from_rgb, _) = extractor().extract(&rgb).unwrap();
    assert_eq!(from_rgb.detections.len(), 1);
    for (a, b) in from_mono.detections[0]
        .corners_px
        .iter()
        .zip(from_rgb.detections[0].corners_px)
    {
        assert!(
            (a[0] - b[0]).abs() < 0.05 && (a[1] - b[1]).abs() < 0.05,
            "{a:?} vs {b:?}"
        );
    }
}
