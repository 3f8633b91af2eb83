//! Reading an MCAP file record by record up to where it is damaged — the way to read a file
//! whose writer died (a SIGKILLed recorder leaves its open chunk half written and no summary).
//! The one reader of recorded files: `recover` copies what it reads into a whole file; `export`,
//! `metrics`, the player and `play` read recordings with it (whole or not).
//!
//! The framing (opcode, length, body) is walked here so that the offset of the damage is known
//! exactly; each record is parsed by the `mcap` crate. A chunk counts only when all of it
//! decompresses and parses: its records are handed on then, or not at all.

use mcap::{read::ChunkReader, records::Record};

/// What reading a file found.
#[derive(Debug, Default)]
pub struct Walked {
    /// The file ended in order: a footer, then the closing magic.
    pub whole: bool,
    /// Chunks read whole (their messages were handed on).
    pub chunks: u64,
    /// Messages handed on, from chunks and outside them.
    pub messages: u64,
    /// The file's length.
    pub len: u64,
    /// Where reading stopped: the end of the last record read whole.
    pub readable: u64,
    /// Why reading stopped before the end (`None` for a whole file, or one that ends exactly
    /// between two records).
    pub damage: Option<String>,
}

impl Walked {
    /// Bytes past the last record read whole.
    pub fn unreadable(&self) -> u64 {
        self.len - self.readable
    }
}

const RECORD_PREFIX: usize = 1 + 8; // opcode, then the body's length (u64 LE)

/// A file that is not an MCAP file at all (damage inside one is [`Walked::damage`]).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("not an MCAP file: it does not start with MCAP's magic bytes")]
pub struct NotMcap;

/// Reads `bytes` as an MCAP file up to its end or its first damage, handing `visit` every
/// record of the data section (chunks replaced by the records inside them; message indexes,
/// which a reader rebuilds, left out). `progress` is told the file offset as reading goes.
/// `visit`'s own error stops the walk and is returned.
pub fn walk<E: From<NotMcap>>(
    bytes: &[u8],
    visit: &mut dyn FnMut(Record<'_>) -> Result<(), E>,
    progress: &mut dyn FnMut(u64),
) -> Result<Walked, E> {
    let magic = mcap::MAGIC;
    if bytes.len() < magic.len() && magic.starts_with(bytes) {
        // Created, then killed before its first flush: nothing in it, but it is one of ours.
        return Ok(Walked {
            len: bytes.len() as u64,
            damage: Some("the file ends inside MCAP's magic bytes: nothing was written".into()),
            ..Walked::default()
        });
    }
    if !bytes.starts_with(magic) {
        return Err(NotMcap.into());
    }
    let mut walked = Walked {
        len: bytes.len() as u64,
        readable: magic.len() as u64,
        ..Walked::default()
    };
    let mut pos = magic.len();
    let mut in_summary = false;
    while pos < bytes.len() {
        let (opcode, body, end) = match frame(bytes, pos) {
            Ok(framed) => framed,
            Err(damage) => {
                walked.damage = Some(damage);
                break;
            }
        };
        let record = match mcap::parse_record(opcode, body) {
            Ok(record) => record,
            Err(e) => {
                walked.damage = Some(format!("record at byte {pos} does not parse: {e}"));
                break;
            }
        };
        match record {
            Record::Footer(_) => {
                walked.readable = end as u64;
                // The closing magic, and nothing after it.
                walked.whole = &bytes[end..] == magic;
                if walked.whole {
                    walked.readable = walked.len;
                } else {
                    walked.damage = Some(format!(
                        "the footer at byte {pos} is not followed by MCAP's closing magic"
                    ));
                }
                break;
            }
            Record::DataEnd(_) => in_summary = true,
            // Repeated schemas and channels, indexes and statistics: the data section had them.
            _ if in_summary => {}
            Record::MessageIndex(_) => {}
            Record::Chunk { header, data } => {
                let records = match unchunk(header, &data) {
                    Ok(records) => records,
                    Err(e) => {
                        walked.damage = Some(format!("chunk at byte {pos} is damaged: {e}"));
                        break;
                    }
                };
                walked.chunks += 1;
                for record in records {
                    walked.messages += u64::from(matches!(record, Record::Message { .. }));
                    visit(record)?;
                }
            }
            record => {
                walked.messages += u64::from(matches!(record, Record::Message { .. }));
                visit(record)?;
            }
        }
        pos = end;
        walked.readable = end as u64;
        progress(walked.readable);
    }
    Ok(walked)
}

/// The record at `pos`: opcode, body and where the next record starts; or why it is cut off.
fn frame(bytes: &[u8], pos: usize) -> Result<(u8, &[u8], usize), String> {
    let left = bytes.len() - pos;
    let Some(prefix) = bytes.get(pos..pos + RECORD_PREFIX) else {
        return Err(format!(
            "the file ends inside a record's opcode and length at byte {pos} ({left} bytes left)"
        ));
    };
    let opcode = prefix[0];
    let mut len = [0u8; 8];
    len.copy_from_slice(&prefix[1..]);
    let len = u64::from_le_bytes(len);
    let body_start = pos + RECORD_PREFIX;
    let end = usize::try_from(len)
        .ok()
        .and_then(|len| body_start.checked_add(len))
        .filter(|end| *end <= bytes.len());
    match end {
        Some(end) => Ok((opcode, &bytes[body_start..end], end)),
        None if len == u64::MAX => Err(format!(
            "the {} at byte {pos} was never finished: its writer stopped while writing it \
             ({left} bytes from there to the end)",
            record_name(opcode)
        )),
        None => Err(format!(
            "the {} at byte {pos} is cut off: it needs {len} bytes, {} are left",
            record_name(opcode),
            left - RECORD_PREFIX
        )),
    }
}

/// What a damage message calls a record.
fn record_name(opcode: u8) -> String {
    use mcap::records::op;
    match opcode {
        op::CHUNK => "chunk".into(),
        op::MESSAGE => "message".into(),
        op::SCHEMA => "schema".into(),
        op::CHANNEL => "channel".into(),
        op::ATTACHMENT => "attachment".into(),
        op::METADATA => "metadata record".into(),
        op::MESSAGE_INDEX => "message index".into(),
        other => format!("record (opcode 0x{other:02x})"),
    }
}

/// A chunk's records, owned, or the first error decompressing or parsing it.
fn unchunk(
    header: mcap::records::ChunkHeader,
    data: &[u8],
) -> mcap::McapResult<Vec<Record<'static>>> {
    ChunkReader::new(header, data)?
        .map(|record| record.map(Record::into_owned))
        .collect()
}

#[cfg(test)]
mod tests {
    use std::{collections::BTreeMap, io::Cursor};

    use super::*;

    /// An MCAP of `chunks` chunks of 10 messages each, as the recorder writes them (zstd,
    /// flushed between chunks).
    fn file(chunks: u64) -> Vec<u8> {
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .create(Cursor::new(Vec::new()))
            .unwrap_or_else(|e| panic!("{e}"));
        let schema = writer.add_schema("s", "jsonschema", b"{}").unwrap_or(0);
        let channel = writer
            .add_channel(schema, "/op/out", "json", &BTreeMap::new())
            .unwrap_or(0);
        for c in 0..chunks {
            for i in 0..10 {
                let header = mcap::records::MessageHeader {
                    channel_id: channel,
                    sequence: (c * 10 + i) as u32,
                    log_time: c * 10 + i,
                    publish_time: 0,
                };
                let _ = writer.write_to_known_channel(&header, br#"{"x":1}"#);
            }
            let _ = writer.flush(); // closes the chunk, as the recorder's flush does
        }
        let _ = writer.finish();
        writer.into_inner().into_inner()
    }

    fn walked(bytes: &[u8]) -> (Walked, u64) {
        let mut messages = 0;
        let walked = walk::<NotMcap>(
            bytes,
            &mut |r| {
                messages += u64::from(matches!(r, Record::Message { .. }));
                Ok(())
            },
            &mut |_| {},
        )
        .unwrap_or_else(|e| panic!("{e}"));
        (walked, messages)
    }

    #[test]
    fn a_whole_file_is_whole_and_a_cut_one_keeps_its_complete_chunks() {
        let bytes = file(3);
        let (whole, messages) = walked(&bytes);
        assert!(whole.whole && whole.damage.is_none(), "{whole:?}");
        assert_eq!((whole.chunks, whole.messages, messages), (3, 30, 30));
        assert_eq!(whole.unreadable(), 0);

        // Cut anywhere: only whole chunks count, never a part of one, and the numbers add up.
        for cut in (8..bytes.len()).step_by(7) {
            let (w, messages) = walked(&bytes[..cut]);
            assert!(!w.whole, "cut at {cut}");
            assert_eq!(w.messages, w.chunks * 10, "cut at {cut}: {w:?}");
            assert_eq!(messages, w.messages);
            assert_eq!(w.readable + w.unreadable(), cut as u64);
            assert!(w.readable <= cut as u64);
        }
    }

    #[test]
    fn an_empty_file_is_cut_short_and_a_foreign_one_is_refused() {
        let (empty, _) = walked(&[]);
        assert!(!empty.whole && empty.damage.is_some() && empty.chunks == 0);
        let foreign = walk::<NotMcap>(b"{\"format\": 1}", &mut |_| Ok(()), &mut |_| {});
        assert!(foreign.is_err_and(|e| e.to_string().contains("not an MCAP file")));
    }
}
