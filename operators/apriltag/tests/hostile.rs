//! Any `Image` a peer can send, in any order, against the extractor under several settings:
//! zero, tiny, huge and mismatched sizes, data of the wrong length (empty to 10⁶ bytes), every
//! encoding, one row or one column, tags cut by the border, stamps and seqs up to u64::MAX and
//! going backwards. No panic (nor a crash of the C library); an image is refused exactly when
//! an independent statement of the rules says so, with that reason; what comes out is finite
//! and stamped as its image.

#![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

use std::cell::RefCell;

use hitl_op_apriltag::{
    render, AprilTagError, Extractor, Params, RefusedImage, MAX_PIXELS, MAX_SIDE,
};
use hitl_schemas::{Chain, Header, Image, ImageEncoding};
use hitl_testkit::edge_u64;
use proptest::prelude::*;

/// Settings that move the smallest image the detector takes, with that side, worked out by
/// hand from what the C library does (not by the operator's code).
fn settings() -> Vec<(Params, usize)> {
    vec![
        (Params::default(), 8),
        (
            Params {
                quad_decimate: 1.0,
                refine_edges: false,
                target_id: Some(5),
                ..Params::default()
            },
            8,
        ),
        // Kernel of 2σ·4 = 8, made odd 9; 15 → 15/3·2 = 10 ≥ 9 but 14 → 8.
        (
            Params {
                quad_decimate: 1.5,
                quad_sigma: 2.0,
                ..Params::default()
            },
            15,
        ),
        // Kernel 5; 17 → 1 + 16/4 = 5, 16 → 4.
        (
            Params {
                quad_decimate: 4.0,
                quad_sigma: -1.0,
                bits_corrected: 0,
                ..Params::default()
            },
            17,
        ),
    ]
}

thread_local! {
    // One extractor per setting for the whole run, as the operator keeps one: building the
    // decode table each case would dominate the test.
    static EXTRACTORS: RefCell<Vec<(Extractor, usize)>> = RefCell::new(
        settings()
            .into_iter()
            .map(|(params, min_side)| (Extractor::new(&params).unwrap(), min_side))
            .collect(),
    );
}

/// How the data's length relates to the image's size.
#[derive(Debug, Clone)]
enum Length {
    Exact,
    Off(i16),
    Empty,
    Small(u16),
    Million,
}

/// What the pixels show.
#[derive(Debug, Clone)]
enum Content {
    Noise(u32),
    Flat(u8),
    /// A tag36h11 drawn by the C library: (id, cell px, left, top), maybe cut by the border.
    Tag(i32, usize, usize, usize),
}

#[derive(Debug, Clone)]
struct Frame {
    width: u32,
    height: u32,
    encoding: ImageEncoding,
    length: Length,
    content: Content,
    seq: u64,
    stamp_ns: u64,
    /// The chain's origin stamp, which may be anything a peer sends.
    origin_ns: u64,
}

fn side() -> impl Strategy<Value = u32> {
    prop_oneof![
        6 => 0..90u32,
        2 => prop::sample::select(vec![0, 1, 2, 3, 4, 7, 8, 9, 13, 14, 15, 16, 17, 48, 49, 81]),
        1 => 90..400u32,
        1 => prop::sample::select(vec![8192, 8193, 32767, 32768, 65535, u32::MAX]),
        1 => any::<u32>(),
    ]
}

fn frame() -> impl Strategy<Value = Frame> {
    let encoding = prop::sample::select(vec![
        ImageEncoding::Mono8,
        ImageEncoding::Rgb8,
        ImageEncoding::Jpeg,
    ]);
    let length = prop_oneof![
        8 => Just(Length::Exact),
        2 => (-4i16..=4).prop_map(Length::Off),
        1 => Just(Length::Empty),
        1 => any::<u16>().prop_map(Length::Small),
        1 => (0..50u8).prop_map(|n| if n == 0 { Length::Million } else { Length::Exact }),
    ];
    let content = prop_oneof![
        2 => any::<u32>().prop_map(Content::Noise),
        1 => any::<u8>().prop_map(Content::Flat),
        3 => (0..587i32, 2..8usize, 0..30usize, 0..30usize)
            .prop_map(|(id, scale, left, top)| Content::Tag(id, scale, left, top)),
    ];
    (
        side(),
        side(),
        encoding,
        length,
        content,
        edge_u64(),
        edge_u64(),
        edge_u64(),
    )
        .prop_map(
            |(width, height, encoding, length, content, seq, stamp_ns, origin_ns)| Frame {
                width,
                height,
                encoding,
                length,
                content,
                seq,
                stamp_ns,
                origin_ns,
            },
        )
}

/// Bytes a well-formed image of this size would have; pixels beyond 4 MiB are not drawn (the
/// data is then a short random length: refused all the same).
const MAX_DRAWN: u64 = 4 << 20;

fn image(frame: &Frame) -> Image {
    let channels: u64 = if frame.encoding == ImageEncoding::Rgb8 {
        3
    } else {
        1
    };
    let (w, h) = (u64::from(frame.width), u64::from(frame.height));
    let exact = w.saturating_mul(h).saturating_mul(channels);
    let drawable = exact <= MAX_DRAWN;
    let len = match frame.length {
        Length::Exact if drawable => exact,
        Length::Off(delta) if drawable => exact.saturating_add_signed(i64::from(delta)),
        Length::Exact | Length::Off(_) => 1234,
        Length::Empty => 0,
        Length::Small(n) => u64::from(n),
        Length::Million => 1_000_000,
    } as usize;
    let mut data = vec![0u8; len];
    match frame.content {
        Content::Noise(mut seed) => {
            for byte in &mut data {
                seed ^= seed << 13;
                seed ^= seed >> 17;
                seed ^= seed << 5;
                *byte = seed as u8;
            }
        }
        Content::Flat(v) => data.fill(v),
        Content::Tag(id, scale, left, top) if drawable && w > 0 && h > 0 => {
            let (mono, _) =
                render::tag36h11_on_canvas(id, scale, left, top, w as usize, h as usize);
            let pixels = mono.data.iter().flat_map(|&v| vec![v; channels as usize]);
            for (byte, v) in data.iter_mut().zip(pixels) {
                *byte = v;
            }
        }
        Content::Tag(..) => data.fill(255),
    }
    Image {
        header: Header {
            seq: frame.seq,
            stamp_ns: frame.stamp_ns,
            ..Default::default()
        },
        width: frame.width,
        height: frame.height,
        encoding: frame.encoding,
        data: data.into(),
        chain: Chain::starting(frame.origin_ns),
    }
}

/// The rules, stated apart from the operator's code: what it must refuse, if anything.
fn expected_refusal(image: &Image, min_side: usize) -> Option<&'static str> {
    let (w, h) = (u64::from(image.width), u64::from(image.height));
    let channels = match image.encoding {
        ImageEncoding::Rgb8 => 3,
        _ => 1,
    };
    if w > MAX_SIDE as u64 || h > MAX_SIDE as u64 || w * h > MAX_PIXELS as u64 {
        Some("too large")
    } else if w < min_side as u64 || h < min_side as u64 {
        Some("too small")
    } else if image.encoding == ImageEncoding::Jpeg {
        Some("compressed")
    } else if image.data.len() as u64 != w * h * channels {
        Some("data length")
    } else {
        None
    }
}

fn reason(refused: &RefusedImage) -> &'static str {
    match refused {
        RefusedImage::TooLarge { .. } => "too large",
        RefusedImage::TooSmall { .. } => "too small",
        RefusedImage::Compressed { .. } => "compressed",
        RefusedImage::DataLength { .. } => "data length",
    }
}

fn check(extractor: &mut Extractor, min_side: usize, image: &Image) -> Result<(), TestCaseError> {
    let expected = expected_refusal(image, min_side);
    match extractor.extract(image) {
        Err(AprilTagError::Refused(refused)) => {
            prop_assert_eq!(Some(reason(&refused)), expected, "{}", refused);
            // The reason names the size the image claimed.
            let size = format!("{}×{}", image.width, image.height);
            prop_assert!(
                refused.to_string().contains(&size) || expected == Some("compressed"),
                "{}",
                refused
            );
        }
        Err(other) => prop_assert!(false, "not a refusal: {other}"),
        Ok((detections, features)) => {
            prop_assert_eq!(expected, None);
            prop_assert_eq!(features.values.len(), 9);
            prop_assert_eq!(features.names.len(), 9);
            prop_assert!(
                features.values.iter().all(|v| v.is_finite()),
                "{:?}",
                features
            );
            prop_assert!(features.valid || features.values.iter().all(|v| *v == 0.0));
            for d in &detections.detections {
                let numbers = d.corners_px.iter().chain([&d.center_px]).flatten();
                prop_assert!(numbers.copied().all(f64::is_finite), "{:?}", d);
                prop_assert!(d.decision_margin.is_finite());
            }
            prop_assert_eq!(detections.header.stamp_ns, image.header.stamp_ns);
            prop_assert_eq!(detections.image_seq, image.header.seq);
            prop_assert_eq!(
                (detections.image_width, detections.image_height),
                (image.width, image.height)
            );
            prop_assert_eq!(features.header.stamp_ns, image.header.stamp_ns);
            prop_assert_eq!(features.source_seq, image.header.seq);
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(hitl_testkit::proptest_config())]

    /// A run of frames (sizes changing, time running back) through one extractor per setting.
    #[test]
    fn any_image_is_detected_on_or_refused_with_its_reason(
        which in 0..4usize,
        frames in prop::collection::vec(frame(), 1..4),
    ) {
        EXTRACTORS.with_borrow_mut(|extractors| {
            let (extractor, min_side) = &mut extractors[which];
            for frame in &frames {
                check(extractor, *min_side, &image(frame))?;
            }
            Ok::<(), TestCaseError>(())
        })?;
    }
}

/// The edges the random frames may miss: every side from 0 to 20 against each setting, in both
/// raw encodings, noise and a tag, right at and around each smallest side.
#[test]
fn every_small_size_is_taken_or_refused_exactly_at_the_smallest_side() {
    EXTRACTORS.with_borrow_mut(|extractors| {
        for (extractor, min_side) in extractors.iter_mut() {
            for width in 0..=20 {
                for height in 0..=20 {
                    for encoding in [ImageEncoding::Mono8, ImageEncoding::Rgb8] {
                        for content in [
                            Content::Noise(width * 31 + height),
                            Content::Tag(1, 1, 0, 0),
                        ] {
                            let frame = Frame {
                                width,
                                height,
                                encoding,
                                length: Length::Exact,
                                content,
                                seq: u64::MAX,
                                stamp_ns: u64::MAX,
                                origin_ns: u64::MAX,
                            };
                            check(extractor, *min_side, &image(&frame)).unwrap();
                        }
                    }
                }
            }
        }
    });
}
