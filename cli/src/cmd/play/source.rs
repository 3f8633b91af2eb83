//! The flow a run was recorded from: the `dataflow.yaml` the recorder attached to its files,
//! and where that file was (`hitl.run` metadata), against which its relative paths resolve.

use std::path::{Path, PathBuf};

use mcap::records::Record;

/// The recorded flow's text and its original path, from the first file that has both.
pub fn recorded_flow(files: &[PathBuf]) -> anyhow::Result<(String, PathBuf)> {
    for file in files {
        let Ok(bytes) = std::fs::read(file) else {
            continue;
        };
        let mut text = None;
        let mut path = None;
        hitl_recording::read::read(&bytes, &mut |record| match record {
            Record::Attachment { header, data, .. } if header.name == "dataflow.yaml" => {
                text = String::from_utf8(data.into_owned()).ok();
            }
            Record::Metadata(metadata) if metadata.name == "hitl.run" => {
                path = metadata.metadata.get("dataflow").map(PathBuf::from);
            }
            _ => {}
        });
        if let (Some(text), Some(path)) = (text, path) {
            return Ok((text, path));
        }
    }
    let first = files.first().map_or(Path::new("?"), |f| f.as_path());
    anyhow::bail!(
        "{}: the recording carries no dataflow.yaml (its recorder was not started by `hitl-flow up`?); give the flow with --flow FILE",
        first.parent().unwrap_or(first).display()
    )
}
