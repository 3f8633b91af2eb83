//! A float field takes any CBOR float width and an integer, as other writers send them
//! (Python's cbor2: doubles, NaN and infinities as half floats); values beyond `f32` become
//! infinities. The bytes are written by hand so the test does not depend on any encoder.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use hitl_schemas::*;

/// A CBOR map of text keys, for hand-built messages.
fn map(entries: &[(&str, Vec<u8>)]) -> Vec<u8> {
    assert!(entries.len() < 24);
    let mut out = vec![0xa0 | entries.len() as u8];
    for (key, value) in entries {
        assert!(key.len() < 24);
        out.push(0x60 | key.len() as u8);
        out.extend_from_slice(key.as_bytes());
        out.extend_from_slice(value);
    }
    out
}

fn double(value: f64) -> Vec<u8> {
    let mut out = vec![0xfb];
    out.extend_from_slice(&value.to_be_bytes());
    out
}

fn single(value: f32) -> Vec<u8> {
    let mut out = vec![0xfa];
    out.extend_from_slice(&value.to_be_bytes());
    out
}

fn half(bits: u16) -> Vec<u8> {
    let mut out = vec![0xf9];
    out.extend_from_slice(&bits.to_be_bytes());
    out
}

fn header() -> Vec<u8> {
    map(&[("seq", vec![0x07]), ("stamp_ns", vec![0x18, 0x2a])])
}

fn gaze(x: Vec<u8>, y: Vec<u8>, confidence: Vec<u8>) -> Gaze {
    let bytes = map(&[
        ("header", header()),
        ("x", x),
        ("y", y),
        ("valid", vec![0xf5]),
        ("confidence", confidence),
    ]);
    decode(&bytes).unwrap()
}

#[test]
fn f32_fields_take_doubles_halves_and_integers() {
    let g = gaze(double(0.25), single(0.5), half(0x3c00)); // half 0x3c00 = 1.0
    assert_eq!((g.x, g.y, g.confidence), (0.25, 0.5, 1.0));
    assert_eq!(g.header.seq, 7);
    let g = gaze(vec![0x00], vec![0x01], vec![0x20]); // 0, 1, -1 as CBOR integers
    assert_eq!((g.x, g.y, g.confidence), (0.0, 1.0, -1.0));
}

#[test]
fn non_finite_and_out_of_range_values_arrive_as_what_they_are() {
    // cbor2's NaN, +inf and -inf are half floats.
    let g = gaze(half(0x7e00), half(0x7c00), half(0xfc00));
    assert!(g.x.is_nan());
    assert_eq!((g.y, g.confidence), (f32::INFINITY, f32::NEG_INFINITY));
    // A double beyond f32's range becomes an infinity; the receiving operator then drops it.
    let g = gaze(double(1e300), double(-1e300), double(1e-300));
    assert_eq!(
        (g.x, g.y, g.confidence),
        (f32::INFINITY, f32::NEG_INFINITY, 0.0)
    );
}

#[test]
fn f64_fields_and_float_vectors_take_every_width() {
    let values = {
        let mut out = vec![0x84];
        out.extend(double(1.5));
        out.extend(single(2.5));
        out.extend(half(0xc000)); // -2.0
        out.push(0x03);
        out
    };
    let bytes = map(&[
        ("header", header()),
        ("source_seq", vec![0x01]),
        ("values", values),
        ("names", vec![0x80]),
        ("valid", vec![0xf5]),
    ]);
    let features: Features = decode(&bytes).unwrap();
    assert_eq!(features.values, vec![1.5, 2.5, -2.0, 3.0]);

    let velocity = map(&[
        ("vx_m_s", single(0.5)),
        ("vy_m_s", vec![0x02]),
        ("vz_m_s", half(0x3800)), // 0.5
        ("yaw_rate_rad_s", double(-0.25)),
    ]);
    let text = |s: &str| {
        let mut out = vec![0x60 | s.len() as u8];
        out.extend_from_slice(s.as_bytes());
        out
    };
    let bytes = map(&[
        ("header", header()),
        ("mode", text("velocity")),
        ("velocity", velocity),
        ("source", text("human")),
    ]);
    let command: VehicleCommand = decode(&bytes).unwrap();
    let v = command.velocity;
    assert_eq!(
        (v.vx_m_s, v.vy_m_s, v.vz_m_s, v.yaw_rate_rad_s),
        (0.5, 2.0, 0.5, -0.25)
    );
}

#[test]
fn a_string_where_a_float_belongs_is_still_an_error() {
    let bytes = map(&[
        ("header", header()),
        ("x", vec![0x61, b'a']),
        ("y", double(0.0)),
        ("valid", vec![0xf4]),
        ("confidence", double(0.0)),
    ]);
    let error = decode::<Gaze>(&bytes).unwrap_err();
    assert_eq!(error.type_name, "Gaze");
}
