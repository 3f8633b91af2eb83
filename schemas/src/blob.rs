//! [`Blob`]: the bytes of a large message field (image pixels, padding), shared rather than
//! copied on the way through the SDK.
//!
//! Sending: [`encode_segments`](crate::encode_segments) leaves every large blob out of the CBOR
//! buffer and hands it to the transport as its own segment, so the pixels are not copied into
//! the encoding. Receiving: [`decode_parts`](crate::decode_parts) decodes from the received buffers
//! and large blobs point into it instead of being copied out. Small blobs are copied: below
//! [`SHARE_THRESHOLD_BYTES`] a copy is cheaper than the bookkeeping, and a copy does not keep the
//! received buffer alive. On the wire a blob is a plain CBOR byte string.

use std::{cell::RefCell, fmt, ops::Deref};

use bytes::Bytes;
use serde::{de, Deserialize, Deserializer, Serialize, Serializer};

/// Blobs at least this large are shared instead of copied.
pub const SHARE_THRESHOLD_BYTES: usize = 4096;

/// Immutable bytes, cheap to clone.
#[derive(Clone, Default, PartialEq, Eq)]
pub struct Blob(Bytes);

impl Blob {
    pub fn new(bytes: impl Into<Bytes>) -> Self {
        Blob(bytes.into())
    }

    /// The underlying shared buffer.
    pub fn to_bytes(&self) -> Bytes {
        self.0.clone()
    }
}

impl Deref for Blob {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        &self.0
    }
}

impl From<Vec<u8>> for Blob {
    fn from(bytes: Vec<u8>) -> Self {
        Blob(bytes.into())
    }
}

impl From<&[u8]> for Blob {
    fn from(bytes: &[u8]) -> Self {
        Blob(Bytes::copy_from_slice(bytes))
    }
}

impl fmt::Debug for Blob {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Blob({} bytes)", self.0.len())
    }
}

thread_local! {
    /// While encoding segments: the large blobs serialised so far, for the writer to recognise.
    static SENDING: RefCell<Option<Vec<Bytes>>> = const { RefCell::new(None) };
    /// While decoding parts: the buffers being decoded, for blobs to point into.
    static RECEIVING: RefCell<Vec<Bytes>> = const { RefCell::new(Vec::new()) };
}

impl Serialize for Blob {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        if self.0.len() >= SHARE_THRESHOLD_BYTES {
            SENDING.with_borrow_mut(|sending| {
                if let Some(sending) = sending {
                    sending.push(self.0.clone());
                }
            });
        }
        serializer.serialize_bytes(&self.0)
    }
}

impl<'de> Deserialize<'de> for Blob {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_byte_buf(BlobVisitor)
    }
}

struct BlobVisitor;

impl<'de> de::Visitor<'de> for BlobVisitor {
    type Value = Blob;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a byte string")
    }

    fn visit_borrowed_bytes<E: de::Error>(self, bytes: &'de [u8]) -> Result<Blob, E> {
        if bytes.len() >= SHARE_THRESHOLD_BYTES {
            let shared = RECEIVING
                .with_borrow(|owners| owners.iter().find_map(|owner| slice_within(owner, bytes)));
            if let Some(shared) = shared {
                return Ok(Blob(shared));
            }
        }
        Ok(Blob::from(bytes))
    }

    fn visit_bytes<E: de::Error>(self, bytes: &[u8]) -> Result<Blob, E> {
        Ok(Blob::from(bytes))
    }

    fn visit_byte_buf<E: de::Error>(self, bytes: Vec<u8>) -> Result<Blob, E> {
        Ok(Blob::from(bytes))
    }

    /// The JSON form (`topic echo`, recordings) is a list of numbers.
    fn visit_seq<A: de::SeqAccess<'de>>(self, mut seq: A) -> Result<Blob, A::Error> {
        let mut bytes = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
        while let Some(byte) = seq.next_element::<u8>()? {
            bytes.push(byte);
        }
        Ok(Blob::from(bytes))
    }
}

/// `part` as a slice of `owner`, if it lies inside it.
fn slice_within(owner: &Bytes, part: &[u8]) -> Option<Bytes> {
    let start = (part.as_ptr() as usize).checked_sub(owner.as_ptr() as usize)?;
    (start + part.len() <= owner.len()).then(|| owner.slice(start..start + part.len()))
}

impl schemars::JsonSchema for Blob {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Blob".into()
    }

    fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        <Vec<u8>>::json_schema(generator)
    }
}

/// One piece of an encoded message: encoded bytes, or a large blob passed through untouched.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Segment {
    Encoded(Vec<u8>),
    Shared(Bytes),
}

/// Runs `encode` with large blobs collected, and splits its output at each of them.
pub(crate) fn with_segments<E>(
    capacity: usize,
    encode: impl FnOnce(&mut SegmentWriter) -> Result<(), E>,
) -> Result<Vec<Segment>, E> {
    SENDING.with_borrow_mut(|sending| *sending = Some(Vec::new()));
    let mut writer = SegmentWriter {
        segments: Vec::with_capacity(1),
        current: Vec::with_capacity(capacity),
    };
    let result = encode(&mut writer);
    SENDING.with_borrow_mut(|sending| *sending = None);
    result?;
    if !writer.current.is_empty() || writer.segments.is_empty() {
        writer.segments.push(Segment::Encoded(writer.current));
    }
    Ok(writer.segments)
}

/// Runs `decode` with `owners` as the buffers large blobs may point into.
pub(crate) fn with_owners<T>(owners: &[Bytes], decode: impl FnOnce() -> T) -> T {
    RECEIVING.with_borrow_mut(|receiving| receiving.extend(owners.iter().cloned()));
    let result = decode();
    RECEIVING.with_borrow_mut(Vec::clear);
    result
}

/// A CBOR reader over buffers in order. What lies within one buffer is lent for the buffers'
/// whole lifetime, which is what lets a byte string be decoded without a copy.
pub(crate) struct PartsReader<'de> {
    parts: &'de [Bytes],
    index: usize,
    offset: usize,
}

impl<'de> PartsReader<'de> {
    pub(crate) fn new(parts: &'de [Bytes]) -> Self {
        PartsReader {
            parts,
            index: 0,
            offset: 0,
        }
    }
}

impl<'de> cbor4ii::core::dec::Read<'de> for PartsReader<'de> {
    type Error = std::convert::Infallible;

    fn fill<'short>(
        &'short mut self,
        _want: usize,
    ) -> Result<cbor4ii::core::dec::Reference<'de, 'short>, Self::Error> {
        while let Some(part) = self.parts.get(self.index) {
            if self.offset < part.len() {
                return Ok(cbor4ii::core::dec::Reference::Long(&part[self.offset..]));
            }
            self.index += 1;
            self.offset = 0;
        }
        Ok(cbor4ii::core::dec::Reference::Long(&[]))
    }

    fn advance(&mut self, n: usize) {
        self.offset += n;
    }
}

/// A CBOR writer that turns a push of a collected blob into a [`Segment::Shared`].
pub(crate) struct SegmentWriter {
    segments: Vec<Segment>,
    current: Vec<u8>,
}

impl cbor4ii::core::enc::Write for SegmentWriter {
    type Error = std::convert::Infallible;

    fn push(&mut self, input: &[u8]) -> Result<(), Self::Error> {
        // Only a push as large as a shareable blob can be one; everything else is copied at once.
        if input.len() < SHARE_THRESHOLD_BYTES {
            self.current.extend_from_slice(input);
            return Ok(());
        }
        let shared = SENDING.with_borrow(|sending| {
            sending.as_ref().and_then(|blobs| {
                blobs
                    .iter()
                    .find(|b| b.as_ptr() == input.as_ptr() && b.len() == input.len())
                    .cloned()
            })
        });
        match shared {
            Some(blob) => {
                self.segments
                    .push(Segment::Encoded(std::mem::take(&mut self.current)));
                self.segments.push(Segment::Shared(blob));
            }
            None => self.current.extend_from_slice(input),
        }
        Ok(())
    }
}
