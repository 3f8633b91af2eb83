//! Large blobs travel as their own segment on send and share the received buffer on decode;
//! the bytes on the wire are the same as a plain encoding.

#![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

use hitl_schemas::*;

fn tick(payload_len: usize) -> Tick {
    Tick {
        header: Header {
            seq: 3,
            stamp_ns: 9,
            ..Default::default()
        },
        count: 5,
        payload: Blob::from((0..payload_len).map(|i| i as u8).collect::<Vec<_>>()),
    }
}

fn concat(segments: &[Segment]) -> Vec<u8> {
    segments
        .iter()
        .flat_map(|s| match s {
            Segment::Encoded(bytes) => bytes.to_vec(),
            Segment::Shared(bytes) => bytes.to_vec(),
        })
        .collect()
}

#[test]
fn segments_concatenate_to_the_plain_encoding() {
    for len in [
        0,
        10,
        SHARE_THRESHOLD_BYTES - 1,
        SHARE_THRESHOLD_BYTES,
        1 << 20,
    ] {
        let message = tick(len);
        let segments = encode_segments(&message, 0).unwrap();
        assert_eq!(
            concat(&segments),
            encode(&message).unwrap(),
            "payload of {len} bytes"
        );
        let shared = segments
            .iter()
            .filter(|s| matches!(s, Segment::Shared(_)))
            .count();
        assert_eq!(
            shared,
            usize::from(len >= SHARE_THRESHOLD_BYTES),
            "payload of {len} bytes"
        );
    }
}

#[test]
fn a_large_shared_blob_is_the_very_bytes_given_to_send() {
    let message = tick(1 << 16);
    let segments = encode_segments(&message, 0).unwrap();
    let Some(Segment::Shared(blob)) = segments.iter().find(|s| matches!(s, Segment::Shared(_)))
    else {
        panic!("no shared segment")
    };
    assert_eq!(
        blob.as_ptr(),
        message.payload.as_ptr(),
        "the blob was copied"
    );
}

#[test]
fn decode_parts_points_large_blobs_into_the_received_buffer() {
    let received = bytes::Bytes::from(encode(&tick(1 << 16)).unwrap());
    let decoded: Tick = decode_parts(std::slice::from_ref(&received)).unwrap();
    assert_eq!(decoded, tick(1 << 16));
    let start = decoded.payload.as_ptr() as usize - received.as_ptr() as usize;
    assert!(
        start < received.len(),
        "payload was copied out of the received buffer"
    );

    let small = bytes::Bytes::from(encode(&tick(100)).unwrap());
    let decoded: Tick = decode_parts(std::slice::from_ref(&small)).unwrap();
    let inside =
        (decoded.payload.as_ptr() as usize).wrapping_sub(small.as_ptr() as usize) < small.len();
    assert!(
        !inside,
        "small blobs are copied so they do not pin the received buffer"
    );
}

#[test]
fn blob_json_form_is_a_list_of_numbers_and_reads_back() {
    let json = serde_json::to_value(tick(3)).unwrap();
    assert_eq!(json["payload"], serde_json::json!([0, 1, 2]));
    let back: Tick = serde_json::from_value(json).unwrap();
    assert_eq!(back, tick(3));
}
