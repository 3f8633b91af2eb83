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
    let flow = write(
        &dir,
        "frames.yaml",
        &expert_flight(
            "frames",
            &format!(
                "spawn_set: eval, seed: 11, write_frames: {}, write_every: 5",
                frames.display()
            ),
            "",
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
    let text = output_text(&out);
    eprintln!("{text}");
    assert!(out.status.success(), "{text}");
}
