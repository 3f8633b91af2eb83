//! Decoding a Zenoh payload with as few copies as possible.
//!
//! A payload is one or more slices: one for a small local message, several when the network
//! fragmented it or when Zenoh moved a large part into shared memory. Each slice becomes a
//! `bytes::Bytes` that merely holds a reference to the payload, and the decoder reads them in
//! place: a large blob (image pixels) inside one slice is not copied at all, one that spans
//! slices is copied once.

use hitl_schemas::{DecodeError, Message};
use zenoh::bytes::ZBytes;

pub(crate) fn decode<M: Message>(payload: &ZBytes) -> Result<M, DecodeError> {
    let mut slices = payload.slices();
    if let (Some(only), None) = (slices.next(), slices.next()) {
        if only.len() < hitl_schemas::SHARE_THRESHOLD_BYTES {
            // Too small to hold a shareable blob: skip the bookkeeping.
            return hitl_schemas::decode(only);
        }
    }
    let parts: Vec<bytes::Bytes> = (0..payload.slices().count())
        .map(|index| {
            bytes::Bytes::from_owner(Slice {
                payload: payload.clone(),
                index,
            })
        })
        .collect();
    hitl_schemas::decode_parts(&parts)
}

/// Slice `index` of a payload, kept alive by a clone of the payload (a reference count).
struct Slice {
    payload: ZBytes,
    index: usize,
}

impl AsRef<[u8]> for Slice {
    fn as_ref(&self) -> &[u8] {
        self.payload.slices().nth(self.index).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hitl_schemas::Tick;
    use zenoh::bytes::ZBytesWriter;

    fn split(bytes: &[u8], cuts: &[usize]) -> ZBytes {
        let mut writer = ZBytes::writer();
        let mut start = 0;
        for &cut in cuts.iter().chain([&bytes.len()]) {
            ZBytesWriter::append(&mut writer, ZBytes::from(bytes[start..cut].to_vec()));
            start = cut;
        }
        writer.finish()
    }

    #[test]
    fn a_message_split_anywhere_decodes_like_the_whole() {
        let tick = Tick {
            count: 9,
            payload: (0..=255).collect::<Vec<u8>>().into(),
            ..Tick::default()
        };
        let bytes = hitl_schemas::encode(&tick).unwrap();
        for step in [1, 7, 100, bytes.len() - 1] {
            let cuts: Vec<usize> = (step..bytes.len()).step_by(step).collect();
            let payload = split(&bytes, &cuts);
            assert_eq!(
                decode::<Tick>(&payload).unwrap(),
                tick,
                "split every {step} bytes"
            );
        }
        let truncated = ZBytes::from(bytes[..bytes.len() / 2].to_vec());
        assert!(decode::<Tick>(&truncated).is_err());
    }

    #[test]
    fn a_large_blob_within_one_slice_is_not_copied() {
        let tick = Tick {
            count: 1,
            payload: vec![7u8; 1 << 16].into(),
            ..Tick::default()
        };
        let bytes = hitl_schemas::encode(&tick).unwrap();
        // As Zenoh delivers it with the blob moved to shared memory: header | blob | rest.
        let blob_start = bytes.len() - (1 << 16);
        for payload in [
            ZBytes::from(bytes.clone()),
            split(&bytes, &[blob_start, bytes.len()]),
        ] {
            let decoded = decode::<Tick>(&payload).unwrap();
            assert_eq!(decoded, tick);
            let inside = payload.slices().any(|slice| {
                (decoded.payload.as_ptr() as usize).wrapping_sub(slice.as_ptr() as usize)
                    < slice.len()
            });
            assert!(
                inside,
                "the blob was copied out of the payload ({} slices)",
                payload.slices().count()
            );
        }
    }
}
