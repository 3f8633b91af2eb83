//! Finding the recorder's runs: a run directory holds a `manifest.json` (docs/recording.md);
//! a directory of runs (`dataflows/recordings/`) holds several.

use std::path::{Path, PathBuf};

use crate::manifest::{Manifest, FORMAT};

/// One run: its directory and its manifest.
#[derive(Debug)]
pub struct Run {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

/// Why a directory holds no run that can be read.
#[derive(Debug, thiserror::Error)]
pub enum RunsError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(
        "{0} is no recording: no manifest.json in it or in any directory inside it (a flow with \
         a `recorder` operator writes them, docs/recording.md)"
    )]
    NoRun(PathBuf),
    #[error("{path} is not a recorder manifest: {source}")]
    NotAManifest {
        path: PathBuf,
        source: serde_json::Error,
    },
    #[error(
        "{path}: manifest format {found} (this hitl-flow reads format {FORMAT}); use the \
         hitl-flow that recorded it"
    )]
    Format { path: PathBuf, found: u32 },
}

/// The run `dir` is, or the runs directly inside it (oldest first, by name: names start with
/// the run's start time).
pub fn load(dir: &Path) -> Result<Vec<Run>, RunsError> {
    if dir.join("manifest.json").is_file() {
        return Ok(vec![read(dir)?]);
    }
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| RunsError::Read {
            path: dir.to_owned(),
            source,
        })?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.join("manifest.json").is_file())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(RunsError::NoRun(dir.to_owned()));
    }
    dirs.iter().map(|d| read(d)).collect()
}

fn read(dir: &Path) -> Result<Run, RunsError> {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path).map_err(|source| RunsError::Read {
        path: path.clone(),
        source,
    })?;
    let manifest: Manifest =
        serde_json::from_str(&text).map_err(|source| RunsError::NotAManifest {
            path: path.clone(),
            source,
        })?;
    if manifest.format != FORMAT {
        return Err(RunsError::Format {
            path,
            found: manifest.format,
        });
    }
    Ok(Run {
        dir: dir.to_owned(),
        manifest,
    })
}
