//! CBOR on the wire: a message is a CBOR map keyed by field name.

use crate::{lenient::Lenient, Message};

/// A message could not be encoded (only possible for a value serde cannot represent).
#[derive(Debug, thiserror::Error)]
#[error("cannot encode {type_name} as CBOR: {reason}")]
pub struct EncodeError {
    pub type_name: &'static str,
    pub reason: String,
}

/// Bytes that are not a valid CBOR encoding of the expected type.
#[derive(Debug, thiserror::Error)]
#[error("payload of {len} bytes is not a valid {type_name}: {reason}")]
pub struct DecodeError {
    pub type_name: &'static str,
    pub len: usize,
    pub reason: String,
}

pub fn encode<M: Message>(message: &M) -> Result<Vec<u8>, EncodeError> {
    cbor4ii::serde::to_vec(Vec::new(), message).map_err(|e| EncodeError {
        type_name: M::TYPE_NAME,
        reason: e.to_string(),
    })
}

pub fn decode<M: Message>(bytes: &[u8]) -> Result<M, DecodeError> {
    within_limit::<M>(bytes.len())?;
    decode_as(M::TYPE_NAME, bytes)
}

/// Refuses, unread, an encoding longer than the type may be ([`Message::MAX_BYTES`]).
fn within_limit<M: Message>(len: usize) -> Result<(), DecodeError> {
    if len <= M::MAX_BYTES {
        return Ok(());
    }
    Err(DecodeError {
        type_name: M::TYPE_NAME,
        len,
        reason: format!(
            "longer than a {} may be ({} bytes), not read",
            M::TYPE_NAME,
            M::MAX_BYTES
        ),
    })
}

/// Encodes `message` as segments: large [`Blob`](crate::Blob)s are not copied into the encoding
/// but returned as their own [`Segment::Shared`](crate::Segment); concatenated, the segments
/// are exactly what [`encode`] produces. `capacity` sizes the encoding buffer (the encoded
/// length of the previous message of a stream is a good guess) so it does not regrow.
pub fn encode_segments<M: Message>(
    message: &M,
    capacity: usize,
) -> Result<Vec<crate::Segment>, EncodeError> {
    crate::blob::with_segments(capacity, |writer| {
        let mut serializer = cbor4ii::serde::Serializer::new(writer);
        message.serialize(&mut serializer).map(|_| ())
    })
    .map_err(|e| EncodeError {
        type_name: M::TYPE_NAME,
        reason: e.to_string(),
    })
}

/// Decodes a message received as one or more buffers (a payload's slices, in order) without
/// joining them: a large [`Blob`](crate::Blob) that lies within one buffer shares it instead of
/// being copied; one that spans buffers is copied once.
pub fn decode_parts<M: Message>(parts: &[bytes::Bytes]) -> Result<M, DecodeError> {
    let len = parts.iter().map(bytes::Bytes::len).sum();
    within_limit::<M>(len)?;
    crate::blob::with_owners(parts, || {
        let mut deserializer =
            cbor4ii::serde::Deserializer::new(crate::blob::PartsReader::new(parts));
        M::deserialize(Lenient(&mut deserializer))
    })
    .map_err(|e| DecodeError {
        type_name: M::TYPE_NAME,
        len,
        reason: e.to_string(),
    })
}

pub(crate) fn decode_as<T: serde::de::DeserializeOwned>(
    type_name: &'static str,
    bytes: &[u8],
) -> Result<T, DecodeError> {
    let reader = cbor4ii::core::utils::SliceReader::new(bytes);
    let mut deserializer = cbor4ii::serde::Deserializer::new(reader);
    T::deserialize(Lenient(&mut deserializer)).map_err(|e| DecodeError {
        type_name,
        len: bytes.len(),
        reason: e.to_string(),
    })
}
