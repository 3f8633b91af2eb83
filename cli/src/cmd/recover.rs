//! `hitl-flow recover FILE...`: a whole MCAP file from one whose writer died — every complete
//! chunk's messages, the schemas, channels, metadata and attachments, with a fresh summary and
//! index, so indexed readers (`mcap info`, Foxglove, Python's `make_reader`) open it as usual.

use std::{
    collections::BTreeSet,
    fs::File,
    io::{BufWriter, Write},
    path::{Path, PathBuf},
    process::ExitCode,
};

use anyhow::Context;
use hitl_recording::walk;
use mcap::{records::Record, Attachment, Compression, WriteOptions, Writer};

use super::export::{progress, warn};

/// Make a whole MCAP file of one whose writer died (a SIGKILLed recorder, a full disk).
///
/// Such a file ends mid-chunk, without its summary: stream readers read it up to there, indexed
/// ones refuse it. `recover` reads it record by record up to the damage and writes what was
/// whole — every complete chunk's messages (times, sequence numbers and bytes unchanged), the
/// schemas, channels, metadata and attachments — to a new file with a summary. The open chunk's
/// messages (at most the recorder's last second, `flush_every_s`) are lost. The input is never
/// changed unless --in-place; a file that is already whole is left alone and nothing is written.
#[derive(Debug, clap::Args)]
#[command(after_help = "Examples:\n  \
    hitl-flow recover recordings/RUN/episode-000003.mcap     # writes episode-000003.recovered.mcap\n  \
    hitl-flow recover recordings/RUN/*.mcap --in-place       # repairs every cut-short file of a run\n  \
    hitl-flow recover cut.mcap --out whole.mcap")]
pub struct Args {
    /// MCAP files to recover.
    #[arg(required = true, value_name = "FILE")]
    files: Vec<PathBuf>,
    /// Where to write the recovered file (one FILE only). Default: FILE.recovered.mcap beside it.
    #[arg(long, value_name = "PATH", conflicts_with = "in_place")]
    out: Option<PathBuf>,
    /// Replace FILE with its recovered copy (written beside it first, then renamed over it), so
    /// the run directory's manifest still names it.
    #[arg(long)]
    in_place: bool,
}

/// What one file's recovery kept.
#[derive(Debug, Default)]
struct Kept {
    schemas: BTreeSet<u16>,
    channels: BTreeSet<u16>,
    messages: u64,
    attachments: u64,
    metadata: u64,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(
        args.out.is_none() || args.files.len() == 1,
        "--out names one output file, but {} FILEs were given: leave --out out (each gets \
         FILE.recovered.mcap beside it) or recover them one at a time",
        args.files.len()
    );
    let total = args
        .files
        .iter()
        .map(|f| std::fs::metadata(f).map_or(0, |m| m.len()))
        .sum();
    let bar = progress(total);
    let mut failed = 0;
    for file in &args.files {
        let out = match (&args.out, args.in_place) {
            (Some(out), _) => out.clone(),
            (None, true) => file.clone(),
            (None, false) => beside(file),
        };
        match recover(file, &out, args.in_place, &bar) {
            Ok(line) => bar.suspend(|| println!("{line}")),
            Err(e) => {
                failed += 1;
                bar.suspend(|| eprintln!("error: {e:#}"));
            }
        }
    }
    bar.finish_and_clear();
    Ok(if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// `dir/name.mcap` → `dir/name.recovered.mcap`.
fn beside(file: &Path) -> PathBuf {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    file.with_file_name(format!("{stem}.recovered.mcap"))
}

/// Recovers `file` into `out`; the line that says what was kept.
fn recover(
    file: &Path,
    out: &Path,
    in_place: bool,
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<String> {
    let name = file.display();
    anyhow::ensure!(
        in_place || !same_file(file, out),
        "{name}: --out is the input itself; use --in-place to replace it"
    );
    let bytes = std::fs::read(file).with_context(|| format!("cannot read {name}"))?;
    let mut partial = out.as_os_str().to_owned();
    partial.push(".recovering");
    let partial = PathBuf::from(partial);
    let mut writer: Option<Writer<BufWriter<File>>> = None;
    let mut kept = Kept::default();
    let start = bar.position();
    let walked = walk::walk(
        &bytes,
        &mut |record| {
            if let Record::Header(header) = &record {
                writer = Some(create(&partial, header)?);
                return Ok(());
            }
            let writer = match &mut writer {
                Some(writer) => writer,
                None => writer.insert(create(&partial, &no_header())?),
            };
            keep(writer, record, &mut kept)
        },
        &mut |read| bar.set_position(start + read),
    );
    bar.set_position(start + bytes.len() as u64);
    let walked = match walked {
        Ok(walked) => walked,
        Err(e) => {
            drop(writer);
            let _ = std::fs::remove_file(&partial);
            return Err(e.context(format!("{name}")));
        }
    };
    if walked.whole {
        drop(writer);
        let _ = std::fs::remove_file(&partial);
        return Ok(format!(
            "{name} is whole (it ends with its summary and footer): nothing to recover, nothing \
             written"
        ));
    }
    let writer = match writer {
        Some(writer) => writer,
        None => create(&partial, &no_header())?,
    };
    finish(writer, &partial, out)?;
    if let Some(damage) = &walked.damage {
        warn(bar, &format!("{name}: {damage}"));
    }
    Ok(format!(
        "{name}: recovered into {} — {} chunks, {} messages kept ({} channels, {} schemas, {} \
         attachments, {} metadata records); {} bytes unreadable at the end",
        out.display(),
        walked.chunks,
        kept.messages,
        kept.channels.len(),
        kept.schemas.len(),
        kept.attachments,
        kept.metadata,
        walked.unreadable()
    ))
}

/// A writer like the recorder's (zstd chunks), keeping the original header's profile.
fn create(path: &Path, header: &mcap::records::Header) -> anyhow::Result<Writer<BufWriter<File>>> {
    let out = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let library = if header.library.is_empty() {
        "hitl-flow recover".to_owned()
    } else {
        format!("{} (recovered by hitl-flow recover)", header.library)
    };
    WriteOptions::new()
        .compression(Some(Compression::Zstd))
        .chunk_size(Some(4 << 20))
        .profile(header.profile.clone())
        .library(library)
        .create(BufWriter::new(out))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// For a file whose header record is unreadable (it is the first record, so this is rare).
fn no_header() -> mcap::records::Header {
    mcap::records::Header {
        profile: String::new(),
        library: String::new(),
    }
}

/// Copies one record of the damaged file's data section.
fn keep(
    writer: &mut Writer<BufWriter<File>>,
    record: Record<'_>,
    kept: &mut Kept,
) -> anyhow::Result<()> {
    match record {
        // A chunk repeats the schemas and channels its messages use; each is written once.
        Record::Schema { header, data } if kept.schemas.insert(header.id) => {
            writer.add_schema_with_id(header.id, &header.name, &header.encoding, &data)?;
        }
        Record::Channel(channel) if kept.channels.insert(channel.id) => {
            writer.add_channel_with_id(
                channel.id,
                channel.schema_id,
                &channel.topic,
                &channel.message_encoding,
                &channel.metadata,
            )?;
        }
        Record::Message { header, data } => {
            writer.write_to_known_channel(&header, &data)?;
            kept.messages += 1;
        }
        Record::Attachment { header, data, .. } => {
            writer.attach(&Attachment {
                log_time: header.log_time,
                create_time: header.create_time,
                name: header.name,
                media_type: header.media_type,
                data,
            })?;
            kept.attachments += 1;
        }
        Record::Metadata(metadata) => {
            writer.write_metadata(&metadata)?;
            kept.metadata += 1;
        }
        // Indexes, statistics and the summary are written anew by `finish`.
        _ => {}
    }
    Ok(())
}

/// Writes the summary, syncs the file and gives it its name.
fn finish(mut writer: Writer<BufWriter<File>>, partial: &Path, out: &Path) -> anyhow::Result<()> {
    let context = || format!("cannot write {}", partial.display());
    writer.finish().with_context(context)?;
    let mut buffered = writer.into_inner();
    buffered.flush().with_context(context)?;
    let file = buffered
        .into_inner()
        .map_err(|e| e.into_error())
        .with_context(context)?;
    file.sync_all().with_context(context)?;
    std::fs::rename(partial, out)
        .with_context(|| format!("cannot rename {} to {}", partial.display(), out.display()))
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}
