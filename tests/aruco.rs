//! The sim renders a true tag36h11: frames it writes while the scripted human flies are checked
//! by OpenCV's ArUco detector (tests/python/aruco_check.py), independent of the AprilTag library.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{process::Command, time::Duration};

use hitl_flow_e2e::*;

#[test]
fn opencv_aruco_finds_the_rendered_tag() {
    let dir = temp_dir("aruco");
    let frames = dir.join("frames");
    let world = repo().join("configs/worlds/goto-tag.yaml");
    let flow = write(
        &dir,
        "frames.yaml",
        &format!(
            r#"
name: frames
operators:
  sim:
    op: sim
    inputs: {{ command: expert/command, episode: task/episode }}
    params: {{ world: {world}, spawn_set: eval, seed: 11, write_frames: {frames}, write_every: 5 }}
  apriltag:
    op: apriltag
    inputs: {{ image: sim/image }}
  expert:
    op: expert
    inputs: {{ pose: sim/pose, target: sim/target, episode: task/episode }}
  task:
    op: task
    inputs: {{ features: apriltag/features, state: sim/state }}
"#,
            world = world.display(),
            frames = frames.display()
        ),
    );
    let mut up = Running::start(&[
        "up",
        flow.to_str().unwrap(),
        "--episodes",
        "3",
        "--timeout",
        "120",
    ]);
    assert!(
        up.wait_exit(Duration::from_secs(150)).success(),
        "{}",
        up.output()
    );
    let out = Command::new(python())
        .arg(repo().join("tests/python/aruco_check.py"))
        .arg(&frames)
        .arg("0")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    assert!(out.status.success(), "{text}");
}
