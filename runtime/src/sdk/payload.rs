//! Decoding a Zenoh payload without joining its fragments first.
//!
//! A large message arrives as several slices; `ZBytes::to_bytes` would copy them into one buffer
//! only for the decoder to copy the bytes again into the message. Reading the slices in place
//! copies each byte once.

use std::io::{BufRead, Read};

use hitl_schemas::{DecodeError, Message};
use zenoh::bytes::ZBytes;

/// Decodes `payload` as `M`: in place when it is one slice, through [`Slices`] when it is many.
pub(crate) fn decode<M: Message>(payload: &ZBytes) -> Result<M, DecodeError> {
    let mut slices = payload.slices();
    match (slices.next(), slices.next()) {
        (Some(only), None) => hitl_schemas::decode(only),
        (None, _) => hitl_schemas::decode(&[]),
        _ => hitl_schemas::decode_from_reader(Slices::new(payload), payload.len()),
    }
}

/// A [`BufRead`] over the slices of a payload, in order, without copying them.
struct Slices<'a> {
    slices: Vec<&'a [u8]>,
    index: usize,
    offset: usize,
}

impl<'a> Slices<'a> {
    fn new(payload: &'a ZBytes) -> Self {
        Slices {
            slices: payload.slices().collect(),
            index: 0,
            offset: 0,
        }
    }
}

impl Read for Slices<'_> {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        let available = self.fill_buf()?;
        let n = available.len().min(out.len());
        out[..n].copy_from_slice(&available[..n]);
        self.consume(n);
        Ok(n)
    }
}

impl BufRead for Slices<'_> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        while let Some(slice) = self.slices.get(self.index) {
            if self.offset < slice.len() {
                return Ok(&slice[self.offset..]);
            }
            self.index += 1;
            self.offset = 0;
        }
        Ok(&[])
    }

    fn consume(&mut self, amount: usize) {
        self.offset += amount;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hitl_schemas::Tick;
    use zenoh::bytes::ZBytesWriter;

    #[test]
    fn a_message_split_at_every_byte_decodes_like_the_whole() {
        let tick = Tick {
            count: 9,
            payload: (0..=255).collect(),
            ..Tick::default()
        };
        let bytes = hitl_schemas::encode(&tick).unwrap();
        for cut in [1, 7, 100, bytes.len() - 1] {
            let mut writer = ZBytes::writer();
            for chunk in bytes.chunks(cut) {
                ZBytesWriter::append(&mut writer, ZBytes::from(chunk.to_vec()));
            }
            let payload = writer.finish();
            assert!(payload.slices().count() > 1 || cut >= bytes.len());
            assert_eq!(
                decode::<Tick>(&payload).unwrap(),
                tick,
                "split every {cut} bytes"
            );
        }
        let truncated = ZBytes::from(bytes[..bytes.len() / 2].to_vec());
        assert!(decode::<Tick>(&truncated).is_err());
    }
}
