//! The camera operator in real flows (the `hitl-flow` binary built with `--features camera`;
//! scripts/test does) over real Zenoh, against fixtures GStreamer makes rather than OpenCV
//! (tests/python/camera_fixture.py): an MJPG AVI, a directory of PNGs and an RTSP server
//! (gst-rtsp-server on 127.0.0.1) that is stopped and started again mid-test. Every frame carries
//! its number in its pixels, so order, loss and repeats are read from the images themselves.
//!
//! No V4L2 device exists here: what is shown for `v4l2:` is the failure line and exit code.

#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    reason = "tests: a panic is a failure"
)]

use std::{
    path::{Path, PathBuf},
    process::Command,
    sync::mpsc,
    time::{Duration, Instant},
};

use hitl_flow_e2e::{events::FlowEvent, events::UpEvents, process::Collected, *};
use hitl_schemas::{Image, ImageEncoding};
use zenoh::Wait;

const WAIT: Duration = Duration::from_secs(60);

/// Debian's python3, which has GStreamer's bindings (python3-gi), not the project's venv.
fn system_python() -> &'static str {
    "/usr/bin/python3"
}

fn fixture(args: &[&str]) {
    let out = Command::new(system_python())
        .arg(repo().join("tests/python/camera_fixture.py"))
        .args(args)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", output_text(&out));
}

/// A frame as the test reads it back: its number (from its pixels), the camera's count of
/// what it published before it (`header.seq`) and its shape.
#[derive(Debug, Clone, PartialEq)]
struct Frame {
    number: u32,
    seq: u64,
    width: u32,
    height: u32,
    encoding: ImageEncoding,
    bytes: usize,
}

/// The number the fixture drew: 16 blocks along the top row of a 640×480 frame, scaled with
/// the frame, most significant bit first, white for 1.
fn frame_number(image: &Image) -> u32 {
    let (w, h) = (image.width as usize, image.height as usize);
    let channels = match image.encoding {
        ImageEncoding::Mono8 => 1,
        ImageEncoding::Rgb8 => 3,
        ImageEncoding::Jpeg => panic!("the test reads raw frames only"),
    };
    let y = 20 * h / 480;
    (0..16).fold(0, |number, bit| {
        let x = (20 + 40 * bit) * w / 640;
        let value = image.data[(y * w + x) * channels];
        (number << 1) | u32::from(value > 127)
    })
}

/// Every image on the camera's output, as it arrives.
struct Frames {
    _session: zenoh::Session,
    rx: mpsc::Receiver<Frame>,
}

impl Frames {
    fn watch(up: &UpEvents, flow: &str) -> Frames {
        let session = client(up.port);
        let (tx, rx) = mpsc::sync_channel(4096);
        session
            .declare_subscriber(format!("hitl/{flow}/camera/image"))
            .callback(move |sample| {
                let image: Image = hitl_schemas::decode(&sample.payload().to_bytes()).unwrap();
                let _ = tx.try_send(Frame {
                    number: frame_number(&image),
                    seq: image.header.seq,
                    width: image.width,
                    height: image.height,
                    encoding: image.encoding,
                    bytes: image.data.len(),
                });
            })
            .background()
            .wait()
            .unwrap();
        Frames {
            _session: session,
            rx,
        }
    }

    /// The next `n` frames; panics if they do not come within `timeout`.
    fn take(&self, n: usize, timeout: Duration) -> Vec<Frame> {
        let deadline = Instant::now() + timeout;
        let mut frames = Vec::with_capacity(n);
        while frames.len() < n {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(frame) => frames.push(frame),
                Err(_) => panic!(
                    "{} of {n} frames within {timeout:?}: {frames:?}",
                    frames.len()
                ),
            }
        }
        frames
    }

    /// The frames up to the one the camera published as its `last_seq`-th. Images are
    /// `Delivery::Droppable`: a link that is congested for a millisecond (a loaded CI machine)
    /// loses a frame, which shows as a gap in `seq`; so this stops at the first frame at or past
    /// `last_seq`, or after `timeout` with what came when that very frame was the one lost.
    fn take_through(&self, last_seq: u64, timeout: Duration) -> Vec<Frame> {
        let deadline = Instant::now() + timeout;
        let mut frames: Vec<Frame> = Vec::new();
        while frames.last().is_none_or(|f| f.seq < last_seq) {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(frame) => frames.push(frame),
                Err(_) => break,
            }
        }
        frames
    }

    /// The frames that came, without waiting.
    fn rest(&self) -> Vec<Frame> {
        self.rx.try_iter().collect()
    }
}

fn camera_flow(dir: &Path, name: &str, params: &str) -> PathBuf {
    // Long enough for the test's subscriber to join, unless the test says otherwise.
    let wait = if params.contains("wait_for_subscribers_s") {
        ""
    } else {
        "wait_for_subscribers_s: 60, "
    };
    write(
        dir,
        "camera.yaml",
        &format!(
            "\
name: {name}
operators:
  camera:
    op: camera
    restart: {{ policy: never }}
    params: {{ {wait}{params} }}
"
        ),
    )
}

fn start(flow: &Path) -> UpEvents {
    let mut up = UpEvents::start(&["up", flow.to_str().unwrap(), "--timeout", "120"]);
    up.wait("the flow started", WAIT, |e| {
        matches!(e, FlowEvent::FlowStarted { .. })
    });
    up
}

fn camera_exit(up: &mut UpEvents) -> Option<i32> {
    match up.wait(
        "the camera's exit",
        WAIT,
        |e| matches!(e, FlowEvent::OperatorExited { operator, .. } if operator == "camera"),
    ) {
        FlowEvent::OperatorExited { code, .. } => code,
        _ => unreachable!("matched above"),
    }
}

fn stop(up: &mut UpEvents) -> String {
    up.signal(libc::SIGINT);
    up.wait_exit(WAIT);
    up.output()
}

fn numbers(frames: &[Frame]) -> Vec<u32> {
    frames.iter().map(|f| f.number).collect()
}

/// What the camera sent, read through what arrived: every frame carries the number its place
/// in the source says (`expected(seq)`), in the order published, and the transport lost at most
/// `max_lost` of the `last_seq + 1` (each a gap in `seq`, never a wrong or repeated frame).
/// Returns the frames lost.
fn assert_published_in_order(
    got: &[Frame],
    last_seq: u64,
    max_lost: u64,
    expected: impl Fn(u64) -> u32,
    output: &str,
) -> u64 {
    let seqs: Vec<u64> = got.iter().map(|f| f.seq).collect();
    assert!(
        seqs.windows(2).all(|w| w[0] < w[1]),
        "published once each, in order: {seqs:?}\n{output}"
    );
    assert!(seqs.iter().all(|&seq| seq <= last_seq), "{seqs:?}");
    let wrong: Vec<&Frame> = got.iter().filter(|f| f.number != expected(f.seq)).collect();
    assert!(
        wrong.is_empty(),
        "each frame where the source has it: {wrong:?}\n{output}"
    );
    let lost = last_seq + 1 - got.len() as u64;
    assert!(
        lost <= max_lost,
        "{lost} of {} frames lost on the way ({seqs:?}): more than a congested link drops\n{output}",
        last_seq + 1
    );
    lost
}

#[test]
fn a_video_file_plays_whole_and_in_order_then_the_camera_ends_cleanly() {
    let dir = temp_dir("camera-file");
    let video = dir.join("counter.avi");
    fixture(&[
        "avi",
        video.to_str().unwrap(),
        "--frames",
        "60",
        "--fps",
        "30",
    ]);
    let flow = camera_flow(&dir, "camera-file", "source: file:counter.avi");
    let mut up = start(&flow);
    let frames = Frames::watch(&up, "camera-file");
    assert_eq!(camera_exit(&mut up), Some(0), "{}", up.output());
    let got = frames.take_through(59, WAIT);
    let output = stop(&mut up);
    assert_published_in_order(&got, 59, 3, |seq| seq as u32, &output);
    assert!(frames.rest().is_empty(), "nothing after the end");
    let first = &got[0];
    assert_eq!(
        (first.width, first.height, first.encoding, first.bytes),
        (640, 480, ImageEncoding::Mono8, 640 * 480)
    );
    let ends: Vec<&str> = output
        .lines()
        .filter(|l| l.contains("end of the source"))
        .collect();
    assert_eq!(ends.len(), 1, "one line at the end: {output}");
    assert!(
        output.contains("60 frames published, 0 unreadable, 0 not converted"),
        "{output}"
    );
}

#[test]
fn a_looped_image_directory_plays_again_in_name_order_scaled_and_in_colour() {
    let dir = temp_dir("camera-dir");
    let images = dir.join("frames");
    std::fs::create_dir_all(&images).unwrap();
    fixture(&["dir", images.to_str().unwrap(), "--frames", "5"]);
    // A file that is no image among them: skipped and counted, never the camera's end.
    std::fs::write(images.join("0002b.png"), b"not a png").unwrap();
    let flow = camera_flow(
        &dir,
        "camera-dir",
        "source: dir:frames, loop: true, encoding: rgb8, width: 320, height: 240, rate_hz: 60",
    );
    let mut up = start(&flow);
    let frames = Frames::watch(&up, "camera-dir");
    let got = frames.take_through(11, WAIT);
    let output = stop(&mut up);
    // Five images, the sixth file no image: 0 1 2 3 4 0 1 2 3 4 0 1 …
    assert_published_in_order(&got, 11, 3, |seq| (seq % 5) as u32, &output);
    assert!(got.iter().all(|f| (f.width, f.height, f.encoding, f.bytes)
        == (320, 240, ImageEncoding::Rgb8, 320 * 240 * 3)));
    assert!(output.contains("0002b.png does not decode"), "{output}");
}

#[test]
fn a_camera_that_is_not_there_is_one_error_line_and_exit_1() {
    let dir = temp_dir("camera-missing");
    let flow = camera_flow(&dir, "camera-missing", "source: \"v4l2:/dev/video99\"");
    let mut up = start(&flow);
    assert_eq!(camera_exit(&mut up), Some(1));
    let output = stop(&mut up);
    let errors: Vec<&str> = output
        .lines()
        .filter(|l| l.contains("ERROR") && l.contains("camera"))
        .collect();
    assert_eq!(errors.len(), 1, "{output}");
    assert!(errors[0].contains("/dev/video99"), "{output}");
    assert!(
        errors[0].contains("ls /dev/video*"),
        "says what to do: {output}"
    );

    // A file that is no video: the same, with its own hint.
    std::fs::write(dir.join("broken.avi"), vec![7u8; 4096]).unwrap();
    let flow = camera_flow(&dir, "camera-broken", "source: file:broken.avi");
    let mut up = start(&flow);
    assert_eq!(camera_exit(&mut up), Some(1));
    let output = stop(&mut up);
    assert!(output.contains("cannot open file:"), "{output}");
}

#[test]
fn check_names_the_missing_file_and_the_param() {
    let dir = temp_dir("camera-check");
    let flow = camera_flow(&dir, "camera-check", "source: file:nowhere.avi");
    let out = Command::new(bin())
        .args(["check", flow.to_str().unwrap()])
        .output()
        .unwrap();
    let text = output_text(&out);
    assert!(!out.status.success(), "{text}");
    assert!(text.contains("nowhere.avi does not exist"), "{text}");
    assert!(
        text.contains("camera.yaml:"),
        "names the file and line: {text}"
    );
    let flow = camera_flow(
        &dir,
        "camera-check2",
        "source: \"v4l2:/dev/video0\", loop: true",
    );
    let out = Command::new(bin())
        .args(["check", flow.to_str().unwrap()])
        .output()
        .unwrap();
    let text = output_text(&out);
    assert!(!out.status.success(), "{text}");
    assert!(text.contains("loop"), "{text}");
}

/// The RTSP server, numbering its frames from `start`; its JSON line says it serves.
fn rtsp_server(port: u16, start: u32) -> Collected {
    let mut server = Collected::spawn(
        Command::new(system_python())
            .arg(repo().join("tests/python/camera_fixture.py"))
            .args(["rtsp", "--port", &port.to_string(), "--fps", "30"])
            .args(["--start", &start.to_string()]),
        "rtsp",
    );
    server.wait_for("\"event\": \"serving\"", WAIT);
    server
}

#[test]
fn an_rtsp_stream_is_waited_for_and_resumes_after_its_server_restarts() {
    let dir = temp_dir("camera-rtsp");
    let port = free_port();
    let flow = camera_flow(
        &dir,
        "camera-rtsp",
        &format!("source: \"rtsp://127.0.0.1:{port}/live\", open_timeout_s: 3, read_timeout_s: 2"),
    );
    // The camera starts before its server: it retries, and exits never.
    let mut up = start(&flow);
    up.ready("camera", WAIT);
    let frames = Frames::watch(&up, "camera-rtsp");
    let server = rtsp_server(port, 0);
    let before = frames.take(30, WAIT);
    let n = numbers(&before);
    assert!(n.windows(2).all(|w| w[0] < w[1]), "in order: {n:?}");
    assert!(n.iter().all(|&v| v < 10_000), "{n:?}");

    drop(server);
    let _server = rtsp_server(port, 10_000);
    // Frames of the first server may still be on their way; then the second's come.
    let deadline = Instant::now() + WAIT;
    let mut after = Vec::new();
    while after.len() < 10 {
        let left = deadline.saturating_duration_since(Instant::now());
        let frame = frames.rx.recv_timeout(left).unwrap_or_else(|_| {
            panic!(
                "{} frames of the restarted server: {}",
                after.len(),
                up.output()
            )
        });
        if frame.number >= 10_000 {
            after.push(frame.number);
        }
    }
    assert!(after.windows(2).all(|w| w[0] < w[1]), "{after:?}");
    let output = stop(&mut up);
    assert!(
        !output.contains("'camera' exited"),
        "a stream never ends the camera: {output}"
    );
    let retry_lines = output.lines().filter(|l| l.contains("retrying")).count();
    assert!(
        (1..=2).contains(&retry_lines),
        "one line per change, not per attempt: {output}"
    );
    assert!(output.contains("streaming again"), "{output}");
}

/// The shipped camera flow, with a file for its camera: checked as shipped, then flown from
/// the command line's overrides, its detector reading every frame and its recorder keeping them.
#[test]
fn the_shipped_camera_flow_checks_and_runs_on_a_file() {
    let shipped = repo().join("dataflows/devices/camera-tags.yaml");
    let out = Command::new(bin())
        .args(["check", shipped.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", output_text(&out));

    let dir = temp_dir("camera-shipped");
    let video = dir.join("counter.avi");
    fixture(&[
        "avi",
        video.to_str().unwrap(),
        "--frames",
        "45",
        "--fps",
        "30",
    ]);
    let source = format!("camera.source=file:{}", video.display());
    let recordings = format!("recorder.dir={}", dir.join("runs").display());
    // `--until camera`: the flow ends with its source, as a flight over a recorded video does.
    let mut up = UpEvents::start(&[
        "up",
        shipped.to_str().unwrap(),
        "--set",
        &source,
        "--set",
        &recordings,
        "--until",
        "camera",
        "--timeout",
        "120",
    ]);
    up.wait("the flow started", WAIT, |e| {
        matches!(e, FlowEvent::FlowStarted { .. })
    });
    let session = client(up.port);
    let (tx, rx) = mpsc::sync_channel(4096);
    session
        .declare_subscriber("hitl/camera-tags/apriltag/detections")
        .callback(move |_| {
            let _ = tx.try_send(());
        })
        .background()
        .wait()
        .unwrap();
    assert!(up.wait_exit(WAIT).success(), "{}", up.output());
    let output = up.output();
    let detections = rx.try_iter().count();
    assert!(detections > 0, "the detector read the frames: {output}");
    assert!(output.contains("45 frames published"), "{output}");
    let recorded: Vec<PathBuf> = walk(&dir.join("runs"))
        .into_iter()
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    assert!(!recorded.is_empty(), "the recorder kept them: {output}");
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    entries
        .filter_map(Result::ok)
        .flat_map(|e| {
            let path = e.path();
            if path.is_dir() {
                walk(&path)
            } else {
                vec![path]
            }
        })
        .collect()
}

/// A server that accepts the connection and never answers holds OpenCV's open for its whole
/// timeout: a Ctrl-C meanwhile still stops the camera at once, cleanly, within `up`'s grace.
#[test]
fn a_stop_during_a_hanging_open_is_a_clean_exit() {
    let dir = temp_dir("camera-hang");
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let flow = camera_flow(
        &dir,
        "camera-hang",
        &format!(
            "source: \"rtsp://127.0.0.1:{port}/live\", open_timeout_s: 120, \
             wait_for_subscribers_s: 0"
        ),
    );
    let mut up = start(&flow);
    // The camera's open is under way once its connection is accepted; it is held open here.
    let (_held, _) = listener.accept().unwrap();
    up.signal(libc::SIGINT);
    let exit = up.wait(
        "the camera's exit",
        WAIT,
        |e| matches!(e, FlowEvent::OperatorExited { operator, .. } if operator == "camera"),
    );
    assert!(
        matches!(
            exit,
            FlowEvent::OperatorExited {
                code: Some(0),
                signal: None,
                ..
            }
        ),
        "stopped, not killed: {exit:?}\n{}",
        up.output()
    );
    up.wait_exit(WAIT);
}

/// A one-frame video looped is that frame again and again (FFmpeg cannot seek in it, so the
/// camera opens it again); a directory none of whose images decode ends with one line instead
/// of spinning.
#[test]
fn looping_a_single_frame_repeats_it_and_a_pass_without_frames_is_an_error() {
    let dir = temp_dir("camera-loop-one");
    let video = dir.join("one.avi");
    fixture(&[
        "avi",
        video.to_str().unwrap(),
        "--frames",
        "1",
        "--fps",
        "30",
    ]);
    let flow = camera_flow(&dir, "camera-loop-one", "source: file:one.avi, loop: true");
    let mut up = start(&flow);
    let frames = Frames::watch(&up, "camera-loop-one");
    let got = frames.take(5, WAIT);
    let output = stop(&mut up);
    assert_eq!(numbers(&got), [0; 5], "{output}");

    let broken = dir.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("0001.png"), b"not a png").unwrap();
    std::fs::write(broken.join("0002.png"), b"nor this").unwrap();
    let flow = camera_flow(
        &dir,
        "camera-loop-broken",
        "source: dir:broken, loop: true, wait_for_subscribers_s: 0",
    );
    let mut up = start(&flow);
    assert_eq!(camera_exit(&mut up), Some(1));
    let output = stop(&mut up);
    assert!(output.contains("no frame in a whole pass"), "{output}");
    let skipped = output.lines().filter(|l| l.contains("skipped")).count();
    assert!(skipped <= 2, "warnings are throttled: {output}");
}
