//! The recorder's loop: typed inputs in, [`Ledger`] steps carried out by handing commands to
//! the writer thread, acknowledgements out. The loop never waits for the disk: a message that
//! finds the writer's queue full is dropped and counted.

use std::{
    collections::BTreeMap,
    path::Path,
    sync::{atomic::Ordering, mpsc::SyncSender, Arc},
};

use hitl_schemas::{EpisodeEvent, EpisodeEventKind, Header};
use hitl_sdk::{now_ns, Node, NodeError, Output, Throttle};

use hitl_recording::{encode::Topic, manifest::Manifest};

use crate::{
    extras,
    ledger::{Fact, Ledger, Step},
    params::Settings,
    subscribe::{subscribe, Arrival, Ev},
    writer::{self, Command, Report, Shared},
    RecorderError,
};

pub fn run(node: &Node, settings: Settings) -> Result<(), NodeError> {
    let started_ns = now_ns();
    let (dir, run) = extras::create_run_dir(
        Path::new(&settings.dir),
        &extras::run_name(started_ns, node.flow()),
    )
    .map_err(|source| {
        // Restarting would not make the directory writable: the flow stops instead.
        NodeError::permanent(RecorderError::RunDir {
            dir: settings.dir.clone(),
            source,
        })
    })?;
    let (extras, warnings) = extras::collect(node.flow(), &run, node.name());
    for warning in warnings {
        tracing::warn!("{warning}");
    }

    let mut events = node.events::<Ev>();
    let mut topics = Vec::new();
    let (mut ledger, first) = Ledger::new(node.flow(), &run, node.name(), started_ns);
    // A bad list was warned about by `collect`; the manifest then lists none.
    ledger.set_overrides(extras::overrides().unwrap_or_default());
    for (name, input) in &node.wiring().inputs {
        let type_name = input
            .r#type
            .clone()
            .ok_or_else(|| NodeError::operator(RecorderError::Untyped(name.clone())))?;
        if !subscribe(&mut events, name, &type_name, topics.len())? {
            let input = name.clone();
            return Err(NodeError::operator(RecorderError::UnknownType {
                input,
                type_name,
            }));
        }
        let topic = match hitl_sdk::keys::parse_data(&input.key) {
            Some((_, operator, output)) => format!("/{operator}/{output}"),
            None => format!("/{name}"),
        };
        ledger.declare(name, &type_name);
        topics.push(Arc::new(Topic::new(
            name.clone(),
            topic,
            input.key.clone(),
            type_name,
        )));
    }
    let reports = events.channel();
    let (commands, receiver) = writer::channel(settings.queue);
    let shared = Arc::new(Shared::default());
    let writer_settings = writer::Settings {
        dir: dir.clone(),
        flush_every: settings.flush_every,
        zstd_level: settings.zstd_level,
        extras: Arc::new(extras),
    };
    let thread = writer::spawn(writer_settings, receiver, Arc::clone(&shared), move |r| {
        reports.send(Ev::Writer(r))
    })
    .map_err(|e| NodeError::operator(RecorderError::Thread(e)))?;
    tracing::info!("recording {} inputs into {}", topics.len(), dir.display());

    let mut shell = Shell {
        commands,
        shared,
        queue: settings.queue,
        saved: node.output_for(crate::SAVED)?,
        ledger,
        ends: BTreeMap::new(),
        full: BTreeMap::new(),
        gaps: BTreeMap::new(),
        failed: None,
    };
    shell.apply(first, None)?;
    while let Some(event) = events.next() {
        shell.event(&topics, event)?;
        if shell.failed.is_some() {
            break;
        }
    }
    // Shutdown: what already arrived was given to the recorder, so it is written too (bounded:
    // a peer may go on sending until the node is gone) — unless the disk refuses it anyway.
    let mut drained = 0usize;
    while let Some(event) = events
        .pending()
        .filter(|_| drained < DRAIN_LIMIT && shell.failed.is_none())
    {
        drained += 1;
        shell.event(&topics, event)?;
    }
    let Shell {
        commands,
        ledger,
        failed,
        ..
    } = shell;
    finish(commands, ledger, events.decode_errors(), thread, &dir)?;
    match failed {
        // The recorder's exit is what stops the experiment: `up` does not restart an operator
        // that failed for good, and stops the flow — no episode takes off unrecorded, and no
        // `save_timeout_s` is waited out for a recorder that is not slow but failing.
        Some(failure) => Err(NodeError::permanent(RecorderError::Disk {
            path: failure.path.display().to_string(),
            error: failure.error,
        })),
        None => Ok(()),
    }
}

struct Shell {
    commands: SyncSender<Command>,
    shared: Arc<Shared>,
    queue: usize,
    saved: Output<EpisodeEvent>,
    ledger: Ledger,
    /// The event that ended each episode not yet acknowledged (its outcome goes into `Saved`).
    ends: BTreeMap<u64, EpisodeEvent>,
    /// Per input: drops because the writer's queue was full (warned at powers of two).
    full: BTreeMap<String, Throttle>,
    /// Per input: seq gaps (warned at powers of two).
    gaps: BTreeMap<String, Throttle>,
    /// The disk refused a write: the recorder stops (what it wrote before stays on disk).
    failed: Option<writer::Failure>,
}

/// Events taken after shutdown at most: the inputs' queues, many times over.
const DRAIN_LIMIT: usize = 1 << 20;

impl Shell {
    fn event(
        &mut self,
        topics: &[Arc<Topic>],
        event: hitl_sdk::Event<Ev>,
    ) -> Result<(), NodeError> {
        match event.value {
            Ev::Message(arrival) => self.message(topics, arrival, event.received_ns),
            Ev::Writer(Report::Closed(closed)) => self.closed(closed),
            Ev::Writer(Report::Failed(failure)) if failure.disk => {
                self.failed.get_or_insert(failure);
                Ok(())
            }
            Ev::Writer(Report::Failed(failure)) => {
                tracing::warn!(
                    "writing failed: {}: {} (nothing more goes into that file)",
                    failure.path.display(),
                    failure.error
                );
                Ok(())
            }
        }
    }

    fn message(
        &mut self,
        topics: &[Arc<Topic>],
        arrival: Arrival,
        received_ns: u64,
    ) -> Result<(), NodeError> {
        let Some(topic) = topics.get(arrival.index) else {
            return Ok(());
        };
        let seq = arrival.header.seq;
        let lost_before = self.lost(&topic.input);
        let steps = self
            .ledger
            .message(&topic.input, seq, received_ns, &arrival.fact);
        let missing = self.lost(&topic.input).saturating_sub(lost_before);
        if missing > 0 {
            // One count per gap, so the log says how often the stream broke, not how long.
            if let Some(count) = self.gaps.entry(topic.input.clone()).or_default().hit() {
                tracing::warn!(
                    "input '{}': {missing} messages missing before seq {seq} ({count} gaps so far)",
                    topic.input
                );
            }
        }
        if let Fact::Episode(event) = &arrival.fact {
            if matches!(
                event.kind,
                EpisodeEventKind::Ended | EpisodeEventKind::Discarded
            ) {
                self.ends.insert(event.episode_id, event.clone());
            }
        }
        self.apply(steps, Some((topic, arrival, received_ns)))
    }

    fn lost(&self, input: &str) -> u64 {
        self.ledger
            .manifest()
            .inputs
            .get(input)
            .map_or(0, |i| i.seqs.lost)
    }

    fn apply(
        &mut self,
        steps: Vec<Step>,
        mut message: Option<(&Arc<Topic>, Arrival, u64)>,
    ) -> Result<(), NodeError> {
        for step in steps {
            let command = match step {
                Step::Open {
                    file,
                    role,
                    episode_id,
                } => {
                    let mut metadata = BTreeMap::from([
                        ("file".to_owned(), file.clone()),
                        ("role".to_owned(), format!("{role:?}").to_lowercase()),
                    ]);
                    if let Some(id) = episode_id {
                        metadata.insert("episode_id".into(), id.to_string());
                    }
                    Command::Open { file, metadata }
                }
                Step::Write { file } => {
                    let Some((topic, arrival, received_ns)) = message.take() else {
                        continue;
                    };
                    if self.shared.in_flight.load(Ordering::Acquire) >= self.queue {
                        self.ledger.dropped(&topic.input, &file);
                        let full = self.full.entry(topic.input.clone()).or_default();
                        if let Some(count) = full.hit() {
                            tracing::warn!(
                                "input '{}': the writer is behind (slow disk?), message dropped ({count} so far)",
                                topic.input
                            );
                        }
                        continue;
                    }
                    self.shared.in_flight.fetch_add(1, Ordering::AcqRel);
                    Command::Write {
                        topic: Arc::clone(topic),
                        log_time: received_ns,
                        publish_time: arrival.header.stamp_ns,
                        body: arrival.body,
                    }
                }
                Step::Close { file, ack } => Command::Close {
                    file,
                    ack,
                    busy: hitl_sdk::flow_time::busy(),
                },
                Step::Manifest => Command::Manifest(manifest_json(self.ledger.manifest())),
            };
            self.commands
                .send(command)
                .map_err(|_| NodeError::operator(RecorderError::WriterGone))?;
        }
        Ok(())
    }

    /// The writer closed a file: acknowledge its episode, if any, and rewrite the manifest.
    fn closed(&mut self, closed: writer::Closed) -> Result<(), NodeError> {
        if let Some(error) = &closed.error {
            tracing::warn!("{}: not saved: {error}", closed.file);
        }
        let acked = self
            .ledger
            .closed(&closed.file, closed.written, closed.error)
            .map(|episode| episode.id);
        if let Some(id) = acked.filter(|id| closed.ack == Some(*id)) {
            let end = self.ends.remove(&id).unwrap_or_default();
            self.saved.send(EpisodeEvent {
                header: Header::default(),
                episode_id: id,
                kind: EpisodeEventKind::Saved,
                outcome: end.outcome,
                episode_kind: end.episode_kind,
                cause: end.cause,
            })?;
            tracing::info!("episode {id} saved ({})", closed.file);
        }
        self.apply(vec![Step::Manifest], None)
    }
}

/// Closes what is open, waits for the writer and writes the final manifest.
fn finish(
    commands: SyncSender<Command>,
    mut ledger: Ledger,
    undecodable: u64,
    thread: std::thread::JoinHandle<Vec<writer::Closed>>,
    dir: &Path,
) -> Result<(), NodeError> {
    for step in ledger.finish(undecodable) {
        if let Step::Close { file, ack } = step {
            commands
                .send(Command::Close {
                    file,
                    ack,
                    busy: hitl_sdk::flow_time::busy(),
                })
                .map_err(|_| NodeError::operator(RecorderError::WriterGone))?;
        }
    }
    drop(commands);
    let closed = thread.join().unwrap_or_default();
    for file in closed {
        ledger.closed(&file.file, file.written, file.error);
    }
    let manifest = ledger.manifest();
    if let Err(e) = crate::durable::replace(&dir.join("manifest.json"), &manifest_json(manifest)) {
        tracing::warn!("cannot write the manifest: {e}");
    }
    let total = |f: fn(&hitl_recording::manifest::InputEntry) -> u64| -> u64 {
        // Counts from peers' seqs may be anything: a sum must saturate, not overflow.
        manifest.inputs.values().map(f).fold(0, u64::saturating_add)
    };
    tracing::info!(
        "done: {} messages in {} files ({} episodes) in {}; {} missing (seq gaps), {} dropped (writer behind), {undecodable} undecodable",
        total(|i| i.seqs.received),
        manifest.files.len(),
        manifest.episodes.len(),
        dir.display(),
        total(|i| i.seqs.lost),
        total(|i| i.dropped),
    );
    Ok(())
}

fn manifest_json(manifest: &Manifest) -> Vec<u8> {
    // A manifest holds strings, numbers and maps with string keys: it always serialises.
    serde_json::to_vec_pretty(manifest).unwrap_or_default()
}
