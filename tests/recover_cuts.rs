//! `hitl-flow recover` on a recorder's file cut at every chunk boundary — where a power cut or a
//! killed recorder leaves it once its last flush reached the disk — and one byte short of each:
//! the recovered file holds exactly the messages of the chunks before the cut, unchanged. Chunk
//! offsets and the expected messages come from the whole file's own summary as the `mcap` crate
//! reads it (not from `hitl_recording::walk`, which `recover` itself uses).

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{path::Path, process::Command};

use hitl_flow_e2e::*;

/// (topic, sequence, log time, publish time, bytes) of one message.
type Msg = (String, u32, u64, u64, Vec<u8>);

fn messages_of(mcap: &[u8]) -> Vec<Msg> {
    mcap::MessageStream::new(mcap)
        .unwrap()
        .map(|m| as_msg(m.unwrap()))
        .collect()
}

fn as_msg(m: mcap::Message) -> Msg {
    (
        m.channel.topic.clone(),
        m.sequence,
        m.log_time,
        m.publish_time,
        m.data.to_vec(),
    )
}

#[test]
fn recover_keeps_exactly_the_chunks_before_any_cut() {
    let dir = temp_dir("recover-cuts");
    // A flush every 50 ms: a few dozen chunks from a short run of ticks.
    let flow = write(
        &dir,
        "flow.yaml",
        r#"
name: recover-cuts
operators:
  ticker: { op: ticker, params: { rate_hz: 200, count: 300 } }
  recorder:
    op: recorder
    inputs: { all: "**" }
    params: { dir: rec, flush_every_s: 0.05 }
"#,
    );
    let mut up = Running::start(&["up", flow.to_str().unwrap(), "--until", "ticker"]);
    let status = up.wait_exit(std::time::Duration::from_secs(120));
    assert!(status.success(), "{}", up.output());
    let run = std::fs::read_dir(dir.join("rec"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let whole = std::fs::read(run.join("between-0000.mcap")).unwrap();
    let summary = mcap::Summary::read(&whole).unwrap().expect("a whole file");
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    assert!(chunks.len() >= 5, "only {} chunks", chunks.len());
    let per_chunk: Vec<Vec<Msg>> = chunks
        .iter()
        .map(|index| {
            summary
                .stream_chunk(&whole, index)
                .unwrap()
                .map(|m| as_msg(m.unwrap()))
                .collect()
        })
        .collect();
    assert_eq!(
        per_chunk.iter().map(Vec::len).sum::<usize>(),
        messages_of(&whole).len(),
        "the chunks hold every message"
    );

    for (k, index) in chunks.iter().enumerate() {
        let end = usize::try_from(index.chunk_start_offset + index.chunk_length).unwrap();
        // At the chunk's end: chunks 0..=k; one byte short: that chunk is the damaged one.
        for (cut, kept) in [(end, k + 1), (end - 1, k)] {
            let expected: Vec<Msg> = per_chunk[..kept].concat();
            let got = recovered(&dir, &whole[..cut], &format!("{k}-{cut}"));
            assert_eq!(
                got.len(),
                expected.len(),
                "cut at {cut} (chunk {k} ends at {end}): message count"
            );
            assert!(got == expected, "cut at {cut}: messages differ");
        }
    }
}

/// `hitl-flow recover` on `cut` (written to a file); the recovered file's messages, read by
/// its summary (so it must be whole).
fn recovered(dir: &Path, cut: &[u8], name: &str) -> Vec<Msg> {
    let input = dir.join(format!("cut-{name}.mcap"));
    let out = dir.join(format!("cut-{name}.recovered.mcap"));
    std::fs::write(&input, cut).unwrap();
    let output = Command::new(bin())
        .arg("recover")
        .arg(&input)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", output_text(&output));
    let bytes = std::fs::read(&out).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("recovered: whole");
    let indexed: usize = summary
        .chunk_indexes
        .iter()
        .map(|index| summary.stream_chunk(&bytes, index).unwrap().count())
        .sum();
    let streamed = messages_of(&bytes);
    assert_eq!(indexed, streamed.len(), "the index names every message");
    std::fs::remove_file(&input).unwrap();
    std::fs::remove_file(&out).unwrap();
    streamed
}
