//! Sample frames on disk: `frame-NNNNNN.pgm` (binary greyscale, any image tool reads it) and
//! `frame-NNNNNN.json` with the pose it was rendered from and where the camera model projects
//! the tag's corners. Independent checks (OpenCV's ArUco detector) read these.

use std::{io::Write, path::Path};

use nalgebra::Vector3;

use hitl_pinhole::Camera;

pub fn write(
    dir: &Path,
    seq: u64,
    camera: &Camera,
    pixels: &[u8],
    position: &Vector3<f64>,
    yaw: f64,
    tag_corners: &[Vector3<f64>; 4],
) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let stem = dir.join(format!("frame-{seq:06}"));
    let mut pgm = Vec::with_capacity(pixels.len() + 20);
    write!(pgm, "P5\n{} {}\n255\n", camera.width, camera.height)?;
    pgm.extend_from_slice(pixels);
    std::fs::write(stem.with_extension("pgm"), pgm)?;
    let corners: Vec<Option<[f64; 2]>> = tag_corners
        .iter()
        .map(|c| camera.project(c).map(|p| [p.x, p.y]))
        .collect();
    let meta = serde_json::json!({
        "seq": seq,
        "position_m": [position.x, position.y, position.z],
        "yaw_rad": yaw,
        "tag_corners_px": corners,
    });
    std::fs::write(stem.with_extension("json"), meta.to_string())
}
