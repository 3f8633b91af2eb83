//! The recorder's core, pure: fed every message's input, seq, receipt time and what it says
//! about episodes, it decides which file each message goes to and keeps the run manifest. It
//! never touches a file; it returns [`Step`]s the shell carries out, and hears back what the
//! writer did ([`Ledger::dropped`], [`Ledger::closed`]).
//!
//! A file per episode, from its `Started` event to its `Ended` or `Discarded` event (both
//! inside it), and one file for what happens between two episodes. The split follows arrival
//! order: a message of the episode that arrives after its end lands in the next file.

use hitl_schemas::{ControlSource, ControlTick, EpisodeEvent, EpisodeEventKind, PolicyAction};

use hitl_recording::manifest::{
    EpisodeEnd, EpisodeEntry, FileEntry, FileRole, InputEntry, Manifest, FORMAT,
};

/// What a message says that the manifest keeps.
#[derive(Debug, Clone, PartialEq)]
pub enum Fact {
    Episode(EpisodeEvent),
    Tick { episode_id: u64, human: bool },
    Action { model_id: String },
    Model { model_id: String, name: String },
    Nothing,
}

impl Fact {
    pub fn tick(tick: &ControlTick) -> Self {
        Fact::Tick {
            episode_id: tick.episode_id,
            human: tick.source == ControlSource::Human,
        }
    }

    pub fn action(action: &PolicyAction) -> Self {
        Fact::Action {
            model_id: action.model_id.clone(),
        }
    }
}

/// What the shell must do, in order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    Open {
        file: String,
        role: FileRole,
        episode_id: Option<u64>,
    },
    /// Write the message into this file.
    Write { file: String },
    /// Close, flush and sync the file; then acknowledge episode `ack` as saved.
    Close { file: String, ack: Option<u64> },
    /// The manifest changed in a way worth writing now (an episode began or ended).
    Manifest,
}

#[derive(Debug)]
pub struct Ledger {
    manifest: Manifest,
    /// Index into `manifest.files` of the file messages go to.
    current: usize,
    /// Index into `manifest.episodes` of the open episode.
    open_episode: Option<usize>,
    between_files: u64,
}

impl Ledger {
    /// A new run, with its first between-episodes file to open.
    pub fn new(flow: &str, run: &str, recorder: &str, started_ns: u64) -> (Self, Vec<Step>) {
        let mut ledger = Ledger {
            manifest: Manifest {
                format: FORMAT,
                flow: flow.into(),
                run: run.into(),
                recorder: recorder.into(),
                started_ns,
                updated_ns: started_ns,
                ..Manifest::default()
            },
            current: 0,
            open_episode: None,
            between_files: 0,
        };
        let open = ledger.open_between();
        (ledger, vec![open, Step::Manifest])
    }

    /// What the command line changed in the flow, for the manifest.
    pub fn set_overrides(&mut self, overrides: Vec<String>) {
        self.manifest.overrides = overrides;
    }

    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Declares an input before anything arrives, so the manifest lists it even if silent.
    pub fn declare(&mut self, input: &str, type_name: &str) {
        self.input(input).r#type = type_name.into();
    }

    /// One message arrived on `input`: where it goes, and what else must happen around it.
    pub fn message(&mut self, input: &str, seq: u64, received_ns: u64, fact: &Fact) -> Vec<Step> {
        self.input(input).seqs.observe(seq);
        self.manifest.updated_ns = self.manifest.updated_ns.max(received_ns);
        let mut steps = Vec::new();
        if let Fact::Episode(event) = fact {
            if event.kind == EpisodeEventKind::Started && self.open_id() != Some(event.episode_id) {
                self.start_episode(event, &mut steps);
            }
        }
        let file = &mut self.manifest.files[self.current];
        let queued = file.queued.entry(input.to_owned()).or_default();
        *queued = queued.saturating_add(1);
        steps.push(Step::Write {
            file: file.name.clone(),
        });
        self.account(fact, &mut steps);
        steps
    }

    /// The writer's queue was full: the message just routed to `file` was not written.
    pub fn dropped(&mut self, input: &str, file: &str) {
        let entry = self.input(input);
        entry.dropped = entry.dropped.saturating_add(1);
        if let Some(file) = self.manifest.files.iter_mut().find(|f| f.name == file) {
            if let Some(queued) = file.queued.get_mut(input) {
                *queued = queued.saturating_sub(1);
            }
        }
    }

    /// The writer closed `file`, having written `written` messages per input (or failed). The
    /// episode to acknowledge as saved, if the file was an episode's and nothing failed.
    pub fn closed(
        &mut self,
        file: &str,
        written: std::collections::BTreeMap<String, u64>,
        error: Option<String>,
    ) -> Option<&EpisodeEntry> {
        let entry = self.manifest.files.iter_mut().find(|f| f.name == file)?;
        entry.written = Some(written);
        entry.closed = true;
        let failed = error.is_some();
        entry.error = error;
        let id = entry
            .episode_id
            .filter(|_| entry.role == FileRole::Episode && !failed)?;
        let episode = self
            .manifest
            .episodes
            .iter_mut()
            .rev()
            .find(|e| e.id == id && e.file == file && e.end != EpisodeEnd::Unfinished)?;
        episode.saved = true;
        Some(episode)
    }

    /// The run ends: the open file is closed, an open episode marked unfinished. `undecodable`:
    /// what arrived and could not be decoded (the SDK counts it).
    pub fn finish(&mut self, undecodable: u64) -> Vec<Step> {
        self.manifest.undecodable = undecodable;
        if let Some(index) = self.open_episode.take() {
            self.manifest.episodes[index].end = EpisodeEnd::Unfinished;
        }
        self.manifest.complete = true;
        vec![
            Step::Close {
                file: self.manifest.files[self.current].name.clone(),
                ack: None,
            },
            Step::Manifest,
        ]
    }

    fn open_id(&self) -> Option<u64> {
        self.open_episode.map(|i| self.manifest.episodes[i].id)
    }

    fn input(&mut self, input: &str) -> &mut InputEntry {
        self.manifest.inputs.entry(input.to_owned()).or_default()
    }

    fn start_episode(&mut self, event: &EpisodeEvent, steps: &mut Vec<Step>) {
        if let Some(index) = self.open_episode.take() {
            // Its end never came (a restarted arbiter): it is kept, marked unfinished.
            self.manifest.episodes[index].end = EpisodeEnd::Unfinished;
        }
        steps.push(Step::Close {
            file: self.manifest.files[self.current].name.clone(),
            ack: None,
        });
        let name = self.unique(format!("episode-{:06}", event.episode_id));
        self.push_file(&name, FileRole::Episode, Some(event.episode_id));
        self.manifest.episodes.push(EpisodeEntry {
            id: event.episode_id,
            kind: event.episode_kind,
            end: EpisodeEnd::Unfinished,
            outcome: event.outcome,
            started_ns: event.header.stamp_ns,
            ended_ns: None,
            duration_s: 0.0,
            interventions: 0,
            human_samples: 0,
            ticks: 0,
            models: Default::default(),
            file: name.clone(),
            saved: false,
        });
        self.open_episode = Some(self.manifest.episodes.len() - 1);
        steps.push(Step::Open {
            file: name,
            role: FileRole::Episode,
            episode_id: Some(event.episode_id),
        });
        steps.push(Step::Manifest);
    }

    /// What the message, now routed, adds to the open episode (or the run).
    fn account(&mut self, fact: &Fact, steps: &mut Vec<Step>) {
        if let Fact::Model { model_id, name } = fact {
            self.manifest.models.insert(model_id.clone(), name.clone());
            return;
        }
        let Some(index) = self.open_episode else {
            return;
        };
        let episode = &mut self.manifest.episodes[index];
        match fact {
            Fact::Episode(event) if event.episode_id == episode.id => match event.kind {
                EpisodeEventKind::InterventionStarted => {
                    episode.interventions = episode.interventions.saturating_add(1);
                }
                EpisodeEventKind::Ended | EpisodeEventKind::Discarded => {
                    let discarded = event.kind == EpisodeEventKind::Discarded;
                    episode.end = if discarded {
                        EpisodeEnd::Discarded
                    } else {
                        EpisodeEnd::Ended
                    };
                    episode.outcome = event.outcome;
                    episode.kind = event.episode_kind;
                    episode.ended_ns = Some(event.header.stamp_ns);
                    let ns = event.header.stamp_ns.saturating_sub(episode.started_ns);
                    episode.duration_s = ns as f64 / 1e9;
                    self.open_episode = None;
                    steps.push(Step::Close {
                        file: episode.file.clone(),
                        ack: Some(event.episode_id),
                    });
                    steps.push(self.open_between());
                    steps.push(Step::Manifest);
                }
                _ => {}
            },
            Fact::Tick { episode_id, human } if *episode_id == episode.id => {
                episode.ticks = episode.ticks.saturating_add(1);
                if *human {
                    episode.human_samples = episode.human_samples.saturating_add(1);
                }
            }
            // A set: inserting a model id seen before changes nothing.
            Fact::Action { model_id } if !model_id.is_empty() => {
                episode.models.insert(model_id.clone());
            }
            _ => {}
        }
    }

    fn open_between(&mut self) -> Step {
        let name = self.unique(format!("between-{:04}", self.between_files));
        self.between_files = self.between_files.saturating_add(1);
        self.push_file(&name, FileRole::Between, None);
        Step::Open {
            file: name,
            role: FileRole::Between,
            episode_id: None,
        }
    }

    fn push_file(&mut self, name: &str, role: FileRole, episode_id: Option<u64>) {
        self.manifest.files.push(FileEntry {
            name: name.into(),
            role,
            episode_id,
            queued: Default::default(),
            written: None,
            closed: false,
            error: None,
        });
        self.current = self.manifest.files.len() - 1;
    }

    /// `stem.mcap`, or `stem-2.mcap`, ... if an episode id came twice (a restarted arbiter).
    fn unique(&self, stem: String) -> String {
        let taken = |name: &str| self.manifest.files.iter().any(|f| f.name == name);
        let mut name = format!("{stem}.mcap");
        let mut n = 2u64;
        while taken(&name) {
            name = format!("{stem}-{n}.mcap");
            n = n.saturating_add(1);
        }
        name
    }
}

#[cfg(test)]
mod tests;
