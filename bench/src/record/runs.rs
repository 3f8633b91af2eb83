//! The recorder's runs in a directory: a run directory holds a `manifest.json`
//! (docs/recording.md), a directory of runs several. The same reading as `hitl-flow`'s
//! (cli/src/cmd/runs.rs), which this crate may not depend on; its home would be
//! hitl-recording, next to the manifest it reads.

use std::path::{Path, PathBuf};

use anyhow::Context;
use hitl_recording::manifest::{Manifest, FORMAT};

/// One run: its directory and its manifest.
pub struct Run {
    pub dir: PathBuf,
    pub manifest: Manifest,
}

/// The run `dir` is, or the runs directly inside it (oldest first, by name: names start with
/// the run's start time).
pub fn load(dir: &Path) -> anyhow::Result<Vec<Run>> {
    if dir.join("manifest.json").is_file() {
        return Ok(vec![read(dir)?]);
    }
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read {}", dir.display()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.join("manifest.json").is_file())
        .collect();
    dirs.sort();
    anyhow::ensure!(
        !dirs.is_empty(),
        "{} is no recording: no manifest.json in it or in any directory inside it",
        dir.display()
    );
    dirs.iter().map(|d| read(d)).collect()
}

fn read(dir: &Path) -> anyhow::Result<Run> {
    let path = dir.join("manifest.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let manifest: Manifest = serde_json::from_str(&text)
        .with_context(|| format!("{} is not a recorder manifest", path.display()))?;
    anyhow::ensure!(
        manifest.format == FORMAT,
        "{}: manifest format {} (this hitl-bench reads format {FORMAT}); use the hitl-bench of \
         the hitl-flow that recorded it",
        path.display(),
        manifest.format
    );
    Ok(Run {
        dir: dir.to_owned(),
        manifest,
    })
}
