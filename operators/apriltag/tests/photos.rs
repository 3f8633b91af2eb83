//! On real photographs (tests/fixtures/photos: NASA Swarmathon cubes, the AprilTag C library's
//! own test images), the operator finds exactly the tags the C library finds in the same pixels
//! with the same settings: the reference is the library through an independent binding
//! (pupil-apriltags, `reference.json`) and, for the library's own test settings, the detections
//! its test expects (`NAME.upstream.txt`). `fetch.sh` there re-creates every file.

#![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

use std::path::PathBuf;

use hitl_op_apriltag::{Extractor, Params};
use hitl_schemas::{Image, ImageEncoding, TagDetection};
use hitl_sdk::parse_params;
use serde::Deserialize;

/// Corners agree this closely with the binding: the same C code on the same pixels (the
/// reference is rounded to 1e-6 px).
const CORNER_TOLERANCE_PX: f64 = 1e-3;
/// The library's own expectations came from a later version of it (3.3+), whose corners
/// differ from 3.2.0's by up to 0.11 px on these photos.
const UPSTREAM_TOLERANCE_PX: f64 = 0.15;

#[derive(Deserialize)]
struct Reference {
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    case: String,
    settings: serde_json::Value,
    detections: std::collections::BTreeMap<String, Vec<Found>>,
}

#[derive(Debug, Deserialize)]
struct Found {
    id: u32,
    decision_margin: f32,
    corners: [[f64; 2]; 4],
}

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/photos")
}

fn reference() -> Reference {
    let text = std::fs::read_to_string(fixtures().join("reference.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// A binary PGM (`P5`, 8 bits), as reference.py writes it, as a mono8 `Image`.
fn photo(name: &str) -> Image {
    let bytes = std::fs::read(fixtures().join(format!("{name}.pgm"))).unwrap();
    let mut header = bytes.splitn(4, |b| *b == b'\n');
    assert_eq!(header.next(), Some(&b"P5"[..]), "{name}: not a binary PGM");
    let size = String::from_utf8(header.next().unwrap().to_vec()).unwrap();
    let (width, height) = size.split_once(' ').unwrap();
    assert_eq!(header.next(), Some(&b"255"[..]), "{name}: not 8-bit");
    let pixels = header.next().unwrap();
    Image {
        width: width.parse().unwrap(),
        height: height.parse().unwrap(),
        encoding: ImageEncoding::Mono8,
        data: pixels.to_vec().into(),
        ..Image::default()
    }
}

fn detect(params: &Params, name: &str) -> Vec<TagDetection> {
    let image = photo(name);
    let (detections, features) = Extractor::new(params).unwrap().extract(&image).unwrap();
    assert!(features.values.iter().all(|v| v.is_finite()));
    assert_eq!(features.valid, !detections.detections.is_empty());
    detections.detections
}

fn farthest_corner(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| [(p[0] - q[0]).abs(), (p[1] - q[1]).abs()])
        .fold(0.0, f64::max)
}

/// Pairs every expected tag with a found one of the same id whose corners are within
/// `tolerance` (each found tag used once); `Err` says what has no partner.
fn same_tags(
    found: &[TagDetection],
    expected: &[(u32, [[f64; 2]; 4])],
    tolerance: f64,
) -> Result<(), String> {
    if found.len() != expected.len() {
        return Err(format!(
            "found {} tags, expected {}",
            found.len(),
            expected.len()
        ));
    }
    let mut unused: Vec<&TagDetection> = found.iter().collect();
    for (id, corners) in expected {
        let Some(at) = unused
            .iter()
            .position(|d| d.id == *id && farthest_corner(&d.corners_px, corners) <= tolerance)
        else {
            let nearest = unused
                .iter()
                .map(|d| farthest_corner(&d.corners_px, corners))
                .fold(f64::INFINITY, f64::min);
            return Err(format!(
                "no tag {id} found at {corners:?} (nearest corners {nearest:.4} px off)"
            ));
        };
        unused.swap_remove(at);
    }
    Ok(())
}

#[test]
fn finds_what_the_c_library_finds_in_the_same_pixels_with_the_same_settings() {
    let reference = reference();
    assert!(reference.cases.len() >= 6, "every case of reference.py");
    for case in &reference.cases {
        let params: Params = parse_params(&case.settings).unwrap();
        for (name, expected) in &case.detections {
            let found = detect(&params, name);
            let tags: Vec<_> = expected.iter().map(|t| (t.id, t.corners)).collect();
            if let Err(why) = same_tags(&found, &tags, CORNER_TOLERANCE_PX) {
                panic!("{} on {name}: {why}", case.case);
            }
            // The most confident tag drives the features: the margins must agree too.
            let margin = |tags: &mut dyn Iterator<Item = f32>| tags.fold(0.0, f32::max);
            let (ours, theirs) = (
                margin(&mut found.iter().map(|d| d.decision_margin)),
                margin(&mut expected.iter().map(|t| t.decision_margin)),
            );
            assert!(
                (ours - theirs).abs() < 1e-3,
                "{}: {ours} vs {theirs}",
                case.case
            );
        }
    }
}

#[test]
fn finds_what_the_c_librarys_own_test_expects() {
    // The settings of test/test_detection.c: full resolution, no edge refinement, 2 bits.
    let params = Params {
        quad_decimate: 1.0,
        refine_edges: false,
        ..Params::default()
    };
    let reference = reference();
    let names: Vec<&String> = reference.cases[0].detections.keys().collect();
    for name in names {
        let text =
            std::fs::read_to_string(fixtures().join(format!("{name}.upstream.txt"))).unwrap();
        // Lines like `0, (277.9247 327.4884), (250.3570 329.7265), …`: the id, four corners.
        let expected: Vec<(u32, [[f64; 2]; 4])> = text
            .lines()
            .filter(|line| !line.trim().is_empty())
            .map(|line| {
                let numbers: Vec<f64> = line
                    .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
                    .filter(|s| !s.is_empty())
                    .map(|s| s.parse().unwrap())
                    .collect();
                let corner = |i: usize| [numbers[1 + 2 * i], numbers[2 + 2 * i]];
                (
                    numbers[0] as u32,
                    [corner(0), corner(1), corner(2), corner(3)],
                )
            })
            .collect();
        let found = detect(&params, name);
        if let Err(why) = same_tags(&found, &expected, UPSTREAM_TOLERANCE_PX) {
            panic!("{name}: {why}");
        }
    }
}

/// What the issue was about: one corrected bit (the operator's old, hard-coded setting) misses
/// tags that the library's default two find.
#[test]
fn two_corrected_bits_find_tags_that_one_misses() {
    let reference = reference();
    let count = |settings: serde_json::Value| -> usize {
        let case = reference
            .cases
            .iter()
            .find(|c| c.settings == settings)
            .unwrap();
        case.detections.values().map(Vec::len).sum()
    };
    let (two, one) = (
        count(serde_json::json!({})),
        count(serde_json::json!({ "bits_corrected": 1 })),
    );
    assert!(two > one, "2 bits: {two} tags, 1 bit: {one}");
    let names: Vec<String> = reference.cases[0].detections.keys().cloned().collect();
    let ours = |params: &Params| -> usize { names.iter().map(|n| detect(params, n).len()).sum() };
    assert_eq!(ours(&Params::default()), two);
    let one_bit = Params {
        bits_corrected: 1,
        ..Params::default()
    };
    assert_eq!(ours(&one_bit), one);
}
