//! Which files a recording is and what is in them: a run directory's files in its manifest's
//! order (or one `.mcap` file), each file's channels, and its records read as a stream up to
//! where it is damaged — a file whose writer died has no summary and a half-written last chunk.

use std::{
    collections::{BTreeMap, BTreeSet, HashMap},
    path::{Path, PathBuf},
};

use mcap::records::Record;
use serde::Deserialize;

/// Why a recording cannot be replayed; each names the path and what to do.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error("{path}: {why}")]
    Unusable { path: String, why: String },
}

fn unusable(path: &Path, why: impl Into<String>) -> RecordingError {
    RecordingError::Unusable {
        path: path.display().to_string(),
        why: why.into(),
    }
}

#[derive(Deserialize)]
struct Manifest {
    #[serde(default)]
    files: Vec<ManifestFile>,
}

#[derive(Deserialize)]
struct ManifestFile {
    name: String,
    #[serde(default)]
    episode_id: Option<u64>,
}

/// The files to replay, in order: `path` itself if it is a file, else the run directory's
/// files as its manifest lists them (only those of `episodes` if given). Files the manifest
/// lists but that are gone are left out with a warning.
pub fn files(path: &Path, episodes: Option<&[u64]>) -> Result<Vec<PathBuf>, RecordingError> {
    let meta = std::fs::metadata(path).map_err(|e| {
        unusable(
            path,
            format!("cannot read it ({e}); name a run directory or one .mcap file"),
        )
    })?;
    if meta.is_file() {
        if episodes.is_some() {
            return Err(unusable(path, "`episodes` picks files of a run directory, but `recording` names one file; name the run's directory"));
        }
        return Ok(vec![path.to_path_buf()]);
    }
    let manifest_path = path.join("manifest.json");
    let text = match std::fs::read(&manifest_path) {
        Ok(text) => text,
        Err(_) => return Err(unusable(path, not_a_run(path))),
    };
    let manifest: Manifest = serde_json::from_slice(&text)
        .map_err(|e| unusable(&manifest_path, format!("not a recorder's manifest: {e}")))?;
    if let Some(wanted) = episodes {
        let have: BTreeSet<u64> = manifest.files.iter().filter_map(|f| f.episode_id).collect();
        if let Some(missing) = wanted.iter().find(|id| !have.contains(id)) {
            let have: Vec<String> = have.iter().map(u64::to_string).collect();
            return Err(unusable(
                path,
                format!(
                    "the run has no episode {missing} (episodes: {})",
                    if have.is_empty() {
                        "none".into()
                    } else {
                        have.join(", ")
                    }
                ),
            ));
        }
    }
    let mut found = Vec::new();
    for file in &manifest.files {
        let chosen = episodes.is_none_or(|ids| file.episode_id.is_some_and(|id| ids.contains(&id)));
        // A name is a file of this directory, never a path out of it.
        if !chosen || file.name.contains('/') {
            continue;
        }
        let at = path.join(&file.name);
        if at.is_file() {
            found.push(at);
        } else {
            tracing::warn!(
                "{}: the manifest lists {}, which is gone; skipped",
                path.display(),
                file.name
            );
        }
    }
    if found.is_empty() {
        return Err(unusable(
            path,
            "no recorded files to replay (the manifest lists none that exist)",
        ));
    }
    Ok(found)
}

/// Why a directory without a manifest is not a run, and which runs it holds if any.
fn not_a_run(path: &Path) -> String {
    let mut runs: Vec<String> = std::fs::read_dir(path)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("manifest.json").is_file())
        .filter_map(|e| e.file_name().into_string().ok())
        .collect();
    runs.sort();
    match runs.as_slice() {
        [] => "not a run directory: it has no manifest.json (a recorder's run directory holds manifest.json and its .mcap files)".into(),
        _ => format!("a directory of runs, not one run: name one of {}", runs.join(", ")),
    }
}

/// One file's records as a stream ([`crate::walk::walk`]); reading stops at the first damage,
/// which is returned.
pub fn read(bytes: &[u8], visit: &mut dyn FnMut(Record<'_>)) -> Option<String> {
    let walked = crate::walk::walk::<crate::walk::NotMcap>(
        bytes,
        &mut |record| {
            visit(record);
            Ok(())
        },
        &mut |_| {},
    );
    match walked {
        Ok(walked) => walked.damage,
        Err(e) => Some(e.to_string()),
    }
}

/// Every topic the files record, with the types (`hitl.type`) it is recorded as.
pub fn topics(files: &[PathBuf]) -> Result<BTreeMap<String, BTreeSet<String>>, RecordingError> {
    let mut topics: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut add = |topic: &str, metadata: &BTreeMap<String, String>| {
        let ty = metadata
            .get("hitl.type")
            .cloned()
            .unwrap_or_else(|| "?".into());
        topics.entry(topic.to_owned()).or_default().insert(ty);
    };
    for file in files {
        let bytes =
            std::fs::read(file).map_err(|e| unusable(file, format!("cannot read it: {e}")))?;
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(unusable(
                file,
                "not an MCAP file (it does not start with MCAP's magic bytes)",
            ));
        }
        // A whole file says in its summary; one whose writer died is read up to the damage.
        if let Ok(Some(summary)) = mcap::Summary::read(&bytes) {
            for channel in summary.channels.values() {
                add(&channel.topic, &channel.metadata);
            }
            continue;
        }
        read(&bytes, &mut |record| {
            if let Record::Channel(channel) = record {
                add(&channel.topic, &channel.metadata);
            }
        });
    }
    Ok(topics)
}

/// `/sim/image (Image), /sim/pose (Pose)`: a recording's topics as errors list them.
pub fn describe(topics: &BTreeMap<String, BTreeSet<String>>) -> String {
    if topics.is_empty() {
        return "no topics at all".into();
    }
    topics
        .iter()
        .map(|(topic, types)| {
            format!(
                "{topic} ({})",
                types.iter().cloned().collect::<Vec<_>>().join("|")
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// What one file gives the replay: the messages of the replayed topics (log time, output index,
/// JSON), the file's span in log time (over all its messages), its attachments, the damage.
#[derive(Debug, Default)]
pub struct FileContent {
    pub messages: Vec<(u64, usize, Vec<u8>)>,
    pub span: Option<(u64, u64)>,
    pub attachments: HashMap<String, Vec<u8>>,
    pub damage: Option<String>,
}

/// Reads one file for the replay of `topics` (topic → output index).
pub fn content(bytes: &[u8], topics: &HashMap<String, usize>) -> FileContent {
    let mut content = FileContent::default();
    let mut channels: HashMap<u16, usize> = HashMap::new();
    let damage = read(bytes, &mut |record| match record {
        Record::Channel(channel) => {
            if let Some(index) = topics.get(&channel.topic) {
                channels.insert(channel.id, *index);
            }
        }
        Record::Message { header, data } => {
            let (first, last) = content.span.unwrap_or((header.log_time, header.log_time));
            content.span = Some((first.min(header.log_time), last.max(header.log_time)));
            if let Some(index) = channels.get(&header.channel_id) {
                content
                    .messages
                    .push((header.log_time, *index, data.into_owned()));
            }
        }
        Record::Attachment { header, data, .. } => {
            content.attachments.insert(header.name, data.into_owned());
        }
        _ => {}
    });
    content.damage = damage;
    // Log times are when the recorder received each message; replay them in that order.
    content.messages.sort_by_key(|(log_time, _, _)| *log_time);
    content
}
