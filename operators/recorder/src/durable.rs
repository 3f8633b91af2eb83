//! What makes written data survive a power cut: a file's bytes reach the disk only with an
//! fsync of the file, and a new file's name only with an fsync of its directory — without the
//! second, a synced file can vanish with the entry that named it.

use std::{
    fs::File,
    io::Write,
    path::{Path, PathBuf},
};

/// Syncs a directory, so the entries created in it (files, subdirectories, renames) survive.
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    File::open(dir)?.sync_all()
}

/// The directory holding `path` ("." for a bare name).
pub fn parent(path: &Path) -> PathBuf {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Replaces `path` with `bytes`: written beside it, synced, renamed over it, the directory
/// synced — never half a file, and on a failure (a full disk) the old one stays as it was.
pub fn replace(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let partial = path.with_extension("json.partial");
    let result = (|| {
        let mut file = File::create(&partial)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&partial, path)?;
        sync_dir(&parent(path))
    })();
    if result.is_err() {
        // A half-written partial only takes the space a full disk lacks.
        let _ = std::fs::remove_file(&partial);
    }
    result
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    #[test]
    fn replace_keeps_the_old_file_when_it_cannot_write_the_new_one() {
        let dir = std::env::temp_dir().join(format!("hitl-durable-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("manifest.json");
        replace(&path, b"one").unwrap();
        replace(&path, b"two").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        // Where the partial cannot be created, the old file stays.
        std::fs::create_dir_all(dir.join("manifest.json.partial")).unwrap();
        assert!(replace(&path, b"three").is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"two");
        assert_eq!(parent(Path::new("manifest.json")), PathBuf::from("."));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
