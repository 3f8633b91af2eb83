//! A directory of images as a camera: its image files in name order (zero-pad the numbers:
//! `0009.png` plays before `0010.png`, `9.png` after `10.png`).

use std::path::{Path, PathBuf};

/// What OpenCV's imgcodecs reads on Debian, by extension (lower case).
const IMAGE_EXTENSIONS: &[&str] = &[
    "png", "jpg", "jpeg", "bmp", "pgm", "ppm", "pbm", "pnm", "tif", "tiff", "webp",
];

/// The directory's images, sorted by name; an error for a directory that is missing, cannot
/// be read or holds none.
pub(crate) fn list(dir: &Path) -> Result<Vec<PathBuf>, String> {
    if !dir.is_dir() {
        return Err(format!("image directory {} does not exist", dir.display()));
    }
    let entries = std::fs::read_dir(dir)
        .map_err(|e| format!("cannot read image directory {}: {e}", dir.display()))?;
    let mut images: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|entry| entry.path())
        .filter(|path| path.is_file() && is_image(path))
        .collect();
    if images.is_empty() {
        return Err(format!(
            "image directory {} holds no images ({})",
            dir.display(),
            IMAGE_EXTENSIONS.join(", ")
        ));
    }
    images.sort();
    Ok(images)
}

fn is_image(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn images_in_name_order_and_nothing_else() {
        let dir = std::env::temp_dir().join(format!("hitl-camera-frames-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("sub.png")).unwrap();
        for name in ["0010.PNG", "0002.jpg", "notes.txt", "0001.pgm"] {
            std::fs::write(dir.join(name), b"").unwrap();
        }
        let names: Vec<String> = list(&dir)
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["0001.pgm", "0002.jpg", "0010.PNG"]);
        std::fs::remove_file(dir.join("0001.pgm")).unwrap();
        std::fs::remove_file(dir.join("0002.jpg")).unwrap();
        std::fs::remove_file(dir.join("0010.PNG")).unwrap();
        assert!(list(&dir).unwrap_err().contains("holds no images"));
        assert!(list(&dir.join("nope"))
            .unwrap_err()
            .contains("does not exist"));
    }
}
