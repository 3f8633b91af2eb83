//! The camera's loop: open, read, pace, convert, publish; a file ends (or loops), a local
//! device that fails ends the operator, a stream that fails is retried with backoff.

use std::sync::Arc;

use hitl_schemas::{Header, Image, ImageEncoding};
use hitl_sdk::{now_ns, Backoff, Barrier, Node, NodeError, Output, RunningFlag, Throttle};

use crate::{
    convert::convert,
    pace::{Admit, Pace},
    reader::{Event, Reader},
    CameraError, Config, IMAGE,
};

/// What happened to the frames, for the last line, and the throttles of their warnings.
#[derive(Debug, Default)]
struct Counts {
    published: u64,
    /// Frames that could not be read (an image file that does not decode).
    skipped: Throttle,
    /// Frames read that could not be converted.
    unconverted: Throttle,
    /// Frames thinned out by `rate_hz` (devices, streams).
    dropped: u64,
    /// Periods a fixed rate fell behind by.
    late: u64,
    /// The first frame's shape was logged.
    announced: bool,
}

/// How one opening of the source ended, and how many frames it published.
struct Pass {
    ended: Ended,
    published: u64,
}

enum Ended {
    /// A file or directory reached its end.
    End,
    /// A stream or device stopped giving frames.
    Lost(String),
    Stopped,
}

/// Where a frame's stamp comes from.
#[derive(Clone, Copy)]
enum Stamp {
    /// A device or stream: when OpenCV handed the frame over.
    Grab,
    /// A file or directory: when its paced time came (reading it was only a read-ahead).
    Publish,
}

pub(crate) fn run(node: Node, config: Config) -> Result<(), NodeError> {
    let config = Arc::new(config);
    let mut output = node.output_for(IMAGE)?;
    let running = node.running_flag();
    let mut counts = Counts::default();
    let result = if config.source.is_network() {
        wait_for_consumer(&output, &config)?;
        stream(&config, &mut output, &running, &mut counts)
    } else {
        local(&config, &mut output, &running, &mut counts)
    };
    if result.is_ok() || counts.published > 0 {
        tracing::info!(
            "{}: {} frames published, {} unreadable, {} not converted, {} thinned by rate_hz, \
             {} periods late",
            config.source,
            counts.published,
            counts.skipped.count(),
            counts.unconverted.count(),
            counts.dropped,
            counts.late
        );
    }
    result
}

/// A file or directory waits for its first subscriber so that no frame is lost; a device or
/// stream is live and waits only as long.
fn wait_for_consumer(output: &Output<Image>, config: &Config) -> Result<(), NodeError> {
    if !config.wait.is_zero() && output.wait_for_consumer(config.wait)? == Barrier::TimedOut {
        tracing::warn!("no subscriber after {:?}; publishing anyway", config.wait);
    }
    Ok(())
}

/// Opens the source on a reader thread: `Ok(None)` when the operator is stopped meanwhile.
fn open(config: &Arc<Config>, running: &RunningFlag) -> Result<Option<Reader>, NodeError> {
    let reader = Reader::start(Arc::clone(config))?;
    match reader.next(running) {
        None => Ok(None),
        Some(Event::Opened) => Ok(Some(reader)),
        Some(Event::Failed(e)) => Err(NodeError::operator(e)),
        // The reader says `Opened` or `Failed` first.
        Some(_) => Err(NodeError::operator(CameraError::ReaderGone)),
    }
}

/// A device, file or directory: a failure to open or read is the operator's end (exit 1, and
/// `restart:` decides); a file's end is a clean one.
fn local(
    config: &Arc<Config>,
    output: &mut Output<Image>,
    running: &RunningFlag,
    counts: &mut Counts,
) -> Result<(), NodeError> {
    // Opened first: a camera that is not there is the first and only line.
    let Some(mut reader) = open(config, running)? else {
        return Ok(());
    };
    tracing::info!("{}: open", config.source);
    wait_for_consumer(output, config)?;
    let mut pace = Pace::new(config.source.is_finite(), config.period);
    let stamp = if config.source.is_finite() {
        Stamp::Publish
    } else {
        Stamp::Grab
    };
    loop {
        let pass = frames(config, &reader, &mut pace, stamp, output, running, counts)?;
        match pass.ended {
            Ended::Stopped => return Ok(()),
            Ended::End if config.params.looped => {
                if pass.published == 0 {
                    return Err(NodeError::operator(CameraError::NoFrames {
                        camera: config.source.to_string(),
                    }));
                }
                // Opened again rather than sought: FFmpeg cannot seek every file (one of a
                // single frame, say), and a directory is listed once anyway.
                let Some(again) = open(config, running)? else {
                    return Ok(());
                };
                reader = again;
                pace.restart();
            }
            Ended::End => {
                tracing::info!("{}: end of the source", config.source);
                return Ok(());
            }
            Ended::Lost(reason) => {
                return Err(NodeError::operator(CameraError::Read {
                    camera: config.source.to_string(),
                    reason,
                }))
            }
        }
    }
}

/// A network stream: never an exit. Opened and reopened with backoff, one line per change of
/// state; nothing is published while it is away. It counts as back at its first frame, not at
/// its opening (a server that accepts and sends nothing is still down).
fn stream(
    config: &Arc<Config>,
    output: &mut Output<Image>,
    running: &RunningFlag,
    counts: &mut Counts,
) -> Result<(), NodeError> {
    let mut backoff = Backoff::default();
    while running.is_running() {
        let reader = Reader::start(Arc::clone(config))?;
        let (reason, was_up) = match reader.next(running) {
            None => return Ok(()),
            Some(Event::Opened) => {
                let mut pace = Pace::new(false, config.period);
                let pass = frames(
                    config,
                    &reader,
                    &mut pace,
                    Stamp::Grab,
                    output,
                    running,
                    counts,
                )?;
                let reason = match pass.ended {
                    Ended::Stopped => return Ok(()),
                    Ended::End => "the stream ended".to_owned(),
                    Ended::Lost(reason) => reason,
                };
                (format!("{}: {reason}", config.source), pass.published > 0)
            }
            // An open that failed names the source; an error OpenCV raised does not.
            Some(Event::Failed(e @ CameraError::Open { .. })) => (e.to_string(), false),
            Some(Event::Failed(e)) => (format!("{}: {e}", config.source), false),
            Some(_) => (CameraError::ReaderGone.to_string(), false),
        };
        if was_up {
            // It was up: say it is lost, and try again at once.
            backoff.recovered();
            backoff.lost(&reason);
            tracing::warn!("{reason}; reconnecting");
            continue;
        }
        let failed = backoff.failed(&reason);
        if failed.changed {
            tracing::warn!("{reason}; retrying every ≤ 5 s");
        }
        if !running.sleep(failed.wait) {
            return Ok(());
        }
    }
    Ok(())
}

/// Reads, paces and publishes frames until the source ends, fails or the operator stops.
fn frames(
    config: &Config,
    reader: &Reader,
    pace: &mut Pace,
    stamp: Stamp,
    output: &mut Output<Image>,
    running: &RunningFlag,
    counts: &mut Counts,
) -> Result<Pass, NodeError> {
    let params = &config.params;
    let mut published = 0;
    let ended = loop {
        let grabbed = match reader.next(running) {
            None => break Ended::Stopped,
            Some(Event::Frame(grabbed)) => grabbed,
            Some(Event::End) if config.source.is_finite() => break Ended::End,
            Some(Event::End) => {
                break Ended::Lost(
                    "no frame (the stream ended, or sent none within read_timeout_s)".into(),
                )
            }
            Some(Event::Skip(reason)) => {
                if let Some(n) = counts.skipped.hit() {
                    tracing::warn!("{}: skipped {reason} ({n} so far)", config.source);
                }
                continue;
            }
            Some(Event::Failed(e)) => break Ended::Lost(e.to_string()),
            Some(Event::Opened) => continue,
        };
        match pace.admit(grabbed.media_ms, running, &mut counts.late) {
            Admit::Publish => {}
            Admit::Drop => {
                counts.dropped += 1;
                continue;
            }
            Admit::Stopped => break Ended::Stopped,
        }
        // Taken before converting: grab → publish is then what the camera adds, for every
        // source.
        let stamp_ns = match stamp {
            Stamp::Grab => grabbed.grab_ns,
            Stamp::Publish => now_ns(),
        };
        let pixels = match convert(
            &grabbed.mat,
            config.size,
            params.encoding,
            config.jpeg_quality,
        ) {
            Ok(pixels) => pixels,
            Err(e) => {
                if let Some(n) = counts.unconverted.hit() {
                    tracing::warn!("{}: frame not published: {e} ({n} so far)", config.source);
                }
                continue;
            }
        };
        if published == 0 {
            first_frame(config, &pixels, counts);
        }
        output.send(Image {
            header: Header {
                stamp_ns,
                ..Header::default()
            },
            width: pixels.width,
            height: pixels.height,
            encoding: pixels.encoding,
            data: pixels.data.into(),
            ..Image::default()
        })?;
        published += 1;
        counts.published += 1;
    };
    Ok(Pass { ended, published })
}

/// The first frame of an opening: the shape once per run; for a stream, that it is up (again).
fn first_frame(config: &Config, pixels: &crate::convert::Pixels, counts: &mut Counts) {
    let again = counts.published > 0;
    if config.source.is_network() {
        let state = if again {
            "streaming again"
        } else {
            "streaming"
        };
        tracing::info!("{}: {state}", config.source);
    }
    if !std::mem::replace(&mut counts.announced, true) {
        tracing::info!(
            "{}: {}×{} {} frames",
            config.source,
            pixels.width,
            pixels.height,
            encoding_name(pixels.encoding)
        );
    }
}

fn encoding_name(encoding: ImageEncoding) -> &'static str {
    match encoding {
        ImageEncoding::Mono8 => "mono8",
        ImageEncoding::Rgb8 => "rgb8",
        ImageEncoding::Jpeg => "jpeg",
    }
}
