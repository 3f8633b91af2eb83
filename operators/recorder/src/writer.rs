//! The writer thread: the only code that touches the disk. It takes [`Command`]s from a bounded
//! queue, encodes each message (JSON, images as base64), writes MCAP files (chunked, zstd) and
//! flushes the open one every `flush_every`, closing its chunk and syncing the file, so a killed
//! recorder — or a power cut — loses at most the last chunk. A slow disk fills the queue, never the operator's loop: the loop drops
//! and counts what does not fit (see `Shared::in_flight`).

use std::{
    collections::BTreeMap,
    fs::File,
    io::BufWriter,
    path::PathBuf,
    sync::{
        atomic::{AtomicUsize, Ordering},
        mpsc::{Receiver, RecvTimeoutError, SyncSender},
        Arc,
    },
    thread::JoinHandle,
    time::{Duration, Instant},
};

use mcap::{records::MessageHeader, Attachment, Compression, WriteOptions, Writer};

use hitl_schemas::Blob;

use hitl_recording::encode::{model_attachment, Body, Topic};

use crate::durable;

/// What travels inside every file: the flow, its params, its models.
#[derive(Debug, Default)]
pub struct Extras {
    /// MCAP metadata records: name → string map.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// MCAP attachments: name, media type, bytes.
    pub attachments: Vec<(String, String, Arc<Vec<u8>>)>,
}

impl Extras {
    /// Whether `bytes` are already one of the attachments (a start model named in the params
    /// is also announced by its policy: attached once is enough).
    fn carries(&self, bytes: &[u8]) -> bool {
        self.attachments
            .iter()
            .any(|(_, _, data)| data.as_slice() == bytes)
    }
}

pub const ONNX_MEDIA_TYPE: &str = "application/x-onnx";

pub enum Command {
    Open {
        file: String,
        /// This file's own metadata (role, episode), beside the shared extras.
        metadata: BTreeMap<String, String>,
    },
    Write {
        topic: Arc<Topic>,
        log_time: u64,
        publish_time: u64,
        body: Body,
    },
    Close {
        file: String,
        ack: Option<u64>,
        /// In flow time, the flow waits while the file is closed: the writer drops this only
        /// after reporting the close, whose acknowledgement the loop then sends.
        busy: hitl_sdk::flow_time::Busy,
    },
    /// Replace `manifest.json` (written beside, then renamed: never half a manifest).
    Manifest(Vec<u8>),
}

/// A file the writer closed.
#[derive(Debug, Clone)]
pub struct Closed {
    pub file: String,
    pub written: BTreeMap<String, u64>,
    pub error: Option<String>,
    pub ack: Option<u64>,
}

/// A write that failed (the first failure of a file, or of the manifest).
#[derive(Debug, Clone)]
pub struct Failure {
    /// Where: the file's (or the manifest's) path.
    pub path: PathBuf,
    pub error: String,
    /// The disk refused it (full, unwritable, gone): every later file would fail too. Otherwise
    /// it is the message's own fault (it did not encode) and only that file stops.
    pub disk: bool,
}

/// What the writer tells the operator's loop.
#[derive(Debug)]
pub enum Report {
    Closed(Closed),
    Failed(Failure),
}

/// Messages (not commands) the loop may have queued and the writer not yet taken.
#[derive(Debug, Default)]
pub struct Shared {
    pub in_flight: AtomicUsize,
}

pub struct Settings {
    pub dir: PathBuf,
    pub flush_every: Duration,
    pub zstd_level: u32,
    pub extras: Arc<Extras>,
}

/// Starts the writer thread. It runs until every sender is dropped, then closes what is open
/// and returns everything it closed.
pub fn spawn(
    settings: Settings,
    commands: Receiver<Command>,
    shared: Arc<Shared>,
    report: impl Fn(Report) + Send + 'static,
) -> std::io::Result<JoinHandle<Vec<Closed>>> {
    std::thread::Builder::new()
        .name("recorder-writer".into())
        .spawn(move || run(&settings, &commands, &shared, &report))
}

/// Commands beyond the message queue's length the queue holds, so that opening and closing
/// files never waits behind messages (a hundred episode boundaries during one stalled write).
pub const COMMAND_ROOM: usize = 256;

pub fn channel(queue: usize) -> (SyncSender<Command>, Receiver<Command>) {
    std::sync::mpsc::sync_channel(queue.saturating_add(COMMAND_ROOM))
}

struct OpenFile {
    name: String,
    path: PathBuf,
    writer: Option<Writer<BufWriter<File>>>,
    /// The file the writer writes, for fsync (the writer owns its own handle).
    sync: Option<File>,
    channels: BTreeMap<(String, String), u16>,
    written: BTreeMap<String, u64>,
    error: Option<String>,
}

fn run(
    settings: &Settings,
    commands: &Receiver<Command>,
    shared: &Shared,
    report: &dyn Fn(Report),
) -> Vec<Closed> {
    let mut open: Vec<OpenFile> = Vec::new();
    let mut closed = Vec::new();
    // The model each policy flies now (by topic), attached to every file from its take-over on.
    let mut flying: BTreeMap<String, (String, Blob)> = BTreeMap::new();
    // wall clock: flushing to disk paces on the machine's time
    let mut deadline = Instant::now() + settings.flush_every;
    loop {
        let wait = deadline.saturating_duration_since(Instant::now());
        match commands.recv_timeout(wait) {
            Ok(Command::Open { file, metadata }) => {
                open.push(OpenFile::create(
                    settings,
                    &file,
                    metadata,
                    flying.values(),
                    report,
                ));
            }
            Ok(Command::Write {
                topic,
                log_time,
                publish_time,
                body,
            }) => {
                shared.in_flight.fetch_sub(1, Ordering::AcqRel);
                if let Body::Model(model) = &body {
                    let attachment = model_attachment(model);
                    if !settings.extras.carries(&attachment.1) {
                        if let Some(file) = open.last_mut() {
                            file.attach(&attachment, report);
                        }
                        flying.insert(topic.topic.clone(), attachment);
                    }
                }
                if let Some(file) = open.last_mut() {
                    file.write(&topic, log_time, publish_time, &body, report);
                }
            }
            Ok(Command::Close { file, ack, busy }) => {
                if ack.is_some() {
                    // An acknowledgement lets the arbiter take off again: first make sure the
                    // disk still takes what follows (the file opened at the episode's end). If it
                    // refuses, that failure is reported before this close, and the recorder
                    // stops instead of acknowledging.
                    for other in open.iter_mut().filter(|f| f.name != file) {
                        other.flush(report);
                    }
                }
                if let Some(at) = open.iter().position(|f| f.name == file) {
                    let done = open.remove(at).close(ack, report);
                    report(Report::Closed(done.clone()));
                    closed.push(done);
                }
                drop(busy);
            }
            Ok(Command::Manifest(json)) => {
                let path = settings.dir.join("manifest.json");
                if let Err(error) = durable::replace(&path, &json) {
                    report(Report::Failed(Failure {
                        path,
                        error: error.to_string(),
                        disk: true,
                    }));
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => break,
        }
        // wall clock: flushing to disk paces on the machine's time
        if Instant::now() >= deadline {
            for file in &mut open {
                file.flush(report);
            }
            // wall clock: flushing to disk paces on the machine's time
            deadline = Instant::now() + settings.flush_every;
        }
    }
    closed.extend(open.into_iter().map(|f| f.close(None, report)));
    closed
}

impl OpenFile {
    fn create<'a>(
        settings: &Settings,
        name: &str,
        metadata: BTreeMap<String, String>,
        models: impl Iterator<Item = &'a (String, Blob)>,
        report: &dyn Fn(Report),
    ) -> Self {
        let mut file = OpenFile {
            name: name.into(),
            path: settings.dir.join(name),
            writer: None,
            sync: None,
            channels: BTreeMap::new(),
            written: BTreeMap::new(),
            error: None,
        };
        let result = (|| -> Result<_, mcap::McapError> {
            let created = File::create(&file.path)?;
            // The new name must survive a power cut as well as the bytes it names.
            durable::sync_dir(&settings.dir)?;
            file.sync = Some(created.try_clone()?);
            let out = BufWriter::new(created);
            let mut writer = WriteOptions::new()
                .compression(Some(Compression::Zstd))
                .compression_level(settings.zstd_level)
                .chunk_size(Some(4 << 20))
                .library(concat!("hitl-flow recorder ", env!("CARGO_PKG_VERSION")))
                .create(out)?;
            writer.write_metadata(&mcap::records::Metadata {
                name: "hitl.file".into(),
                metadata,
            })?;
            for (name, map) in &settings.extras.metadata {
                writer.write_metadata(&mcap::records::Metadata {
                    name: name.clone(),
                    metadata: map.clone(),
                })?;
            }
            for (name, media_type, data) in &settings.extras.attachments {
                attach(&mut writer, name, media_type, data)?;
            }
            for (name, data) in models {
                attach(&mut writer, name, ONNX_MEDIA_TYPE, data)?;
            }
            writer.flush()?;
            Ok(writer)
        })();
        match result {
            Ok(writer) => {
                file.writer = Some(writer);
                file.sync_data(report);
            }
            // Creating a file touches nothing but the disk.
            Err(error) => file.fail(describe(&error), true, report),
        }
        file
    }

    fn write(
        &mut self,
        topic: &Topic,
        log_time: u64,
        publish_time: u64,
        body: &Body,
        report: &dyn Fn(Report),
    ) {
        let Some(writer) = self.writer.as_mut() else {
            return; // failed before: counted as not written when the file closes
        };
        // Err((why, whether the disk refused it)).
        let mcap = |e: mcap::McapError| (describe(&e), is_disk(&e));
        let result = (|| -> Result<(), (String, bool)> {
            let encoded = body.encode(topic).map_err(|e| (e.to_string(), false))?;
            let key = (topic.topic.clone(), encoded.schema_name.clone());
            let channel = match self.channels.get(&key) {
                Some(id) => *id,
                None => {
                    let schema = writer
                        .add_schema(&encoded.schema_name, "jsonschema", encoded.schema)
                        .map_err(mcap)?;
                    let metadata = BTreeMap::from([
                        ("hitl.type".to_owned(), topic.type_name.clone()),
                        ("hitl.key".to_owned(), topic.key.clone()),
                        ("hitl.input".to_owned(), topic.input.clone()),
                    ]);
                    let id = writer
                        .add_channel(schema, &topic.topic, "json", &metadata)
                        .map_err(mcap)?;
                    self.channels.insert(key, id);
                    id
                }
            };
            let header = MessageHeader {
                channel_id: channel,
                // MCAP's sequence is 32 bits; the full seq is in the message's header.
                sequence: u32::try_from(body_seq(body)).unwrap_or(u32::MAX),
                log_time,
                publish_time,
            };
            writer
                .write_to_known_channel(&header, &encoded.data)
                .map_err(mcap)
        })();
        match result {
            Ok(()) => {
                let count = self.written.entry(topic.input.clone()).or_default();
                *count = count.saturating_add(1);
            }
            Err((error, disk)) => self.fail(error, disk, report),
        }
    }

    /// Attaches a model that took over while this file is open.
    fn attach(&mut self, (name, data): &(String, Blob), report: &dyn Fn(Report)) {
        let Some(writer) = self.writer.as_mut() else {
            return;
        };
        if let Err(error) = attach(writer, name, ONNX_MEDIA_TYPE, data) {
            self.fail(describe(&error), is_disk(&error), report);
        }
    }

    /// Closes the open chunk and syncs the file: once this returns, everything written so far
    /// is on the disk, whatever happens to the machine next.
    fn flush(&mut self, report: &dyn Fn(Report)) {
        match self.writer.as_mut().map(Writer::flush) {
            Some(Err(error)) => self.fail(describe(&error), true, report),
            Some(Ok(())) => self.sync_data(report),
            None => {}
        }
    }

    fn sync_data(&mut self, report: &dyn Fn(Report)) {
        if let Some(Err(error)) = self.sync.as_ref().map(File::sync_data) {
            self.fail(error.to_string(), true, report);
        }
    }

    fn fail(&mut self, error: String, disk: bool, report: &dyn Fn(Report)) {
        if self.error.is_none() {
            report(Report::Failed(Failure {
                path: self.path.clone(),
                error: error.clone(),
                disk,
            }));
            self.error = Some(error);
        }
        // Dropping a failed writer tries to finish it; nothing more is written.
        self.writer = None;
    }

    fn close(mut self, ack: Option<u64>, report: &dyn Fn(Report)) -> Closed {
        if let Some(mut writer) = self.writer.take() {
            let result = writer.finish().map_err(|e| describe(&e)).and_then(|_| {
                let file = writer
                    .into_inner()
                    .into_inner()
                    .map_err(|e| e.to_string())?;
                // Saved means on disk: the acknowledgement waits for this.
                file.sync_all().map_err(|e| e.to_string())
            });
            if let Err(error) = result {
                // Finishing and syncing touch nothing but the disk.
                self.fail(error, true, report);
            }
        }
        Closed {
            file: self.name,
            written: self.written,
            error: self.error,
            ack,
        }
    }
}

fn attach(
    writer: &mut Writer<BufWriter<File>>,
    name: &str,
    media_type: &str,
    data: &[u8],
) -> Result<(), mcap::McapError> {
    let now = hitl_sdk::now_ns();
    writer.attach(&Attachment {
        log_time: now,
        create_time: now,
        name: name.into(),
        media_type: media_type.into(),
        data: std::borrow::Cow::Borrowed(data),
    })
}

/// The error as a person needs it: for I/O, the system's own words ("No space left on device"),
/// which mcap's message for its `Io` variant leaves out.
fn describe(error: &mcap::McapError) -> String {
    match error {
        mcap::McapError::Io(io) => io.to_string(),
        other => other.to_string(),
    }
}

/// Whether the disk refused a write (as opposed to the message or the format).
fn is_disk(error: &mcap::McapError) -> bool {
    matches!(error, mcap::McapError::Io(_))
}

/// The seq of the message's own header, for MCAP's sequence field.
fn body_seq(body: &Body) -> u64 {
    match body {
        Body::Image(image) => image.header.seq,
        Body::Json(message) => message.seq(),
        Body::Model(model) => model.header.seq,
    }
}

#[cfg(test)]
mod tests;
