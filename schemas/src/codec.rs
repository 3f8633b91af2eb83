//! CBOR on the wire: a message is a CBOR map keyed by field name.

use crate::Message;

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
    encode_into(Vec::new(), message)
}

/// Encodes `message` appended to `buffer`. Give it a buffer with the capacity the message needs
/// and large messages are written without a single reallocation.
pub fn encode_into<M: Message>(buffer: Vec<u8>, message: &M) -> Result<Vec<u8>, EncodeError> {
    cbor4ii::serde::to_vec(buffer, message).map_err(|e| EncodeError {
        type_name: M::TYPE_NAME,
        reason: e.to_string(),
    })
}

pub fn decode<M: Message>(bytes: &[u8]) -> Result<M, DecodeError> {
    decode_as(M::TYPE_NAME, bytes)
}

/// Decodes a message spread over several buffers (a fragmented network payload) without first
/// joining them: byte strings are copied once, straight into the message. `len` is the total
/// size, for the error message.
pub fn decode_from_reader<M: Message>(
    reader: impl std::io::BufRead,
    len: usize,
) -> Result<M, DecodeError> {
    cbor4ii::serde::from_reader(reader).map_err(|e| DecodeError {
        type_name: M::TYPE_NAME,
        len,
        reason: e.to_string(),
    })
}

pub(crate) fn decode_as<T: serde::de::DeserializeOwned>(
    type_name: &'static str,
    bytes: &[u8],
) -> Result<T, DecodeError> {
    cbor4ii::serde::from_slice(bytes).map_err(|e| DecodeError {
        type_name,
        len: bytes.len(),
        reason: e.to_string(),
    })
}
