//! The camera's loop: open, read, pace, convert, publish; a file ends (or loops), a local
//! device that fails ends the operator, a stream that fails is retried with backoff.

use hitl_schemas::{Header, Image, ImageEncoding};
use hitl_sdk::{Backoff, Barrier, Node, NodeError, Output, RunningFlag};

use crate::{
    capture::{Capture, Next},
    convert::convert,
    pace::{Admit, Pace},
    CameraError, Config, IMAGE,
};

/// What happened to the frames, for the last line.
#[derive(Debug, Default)]
struct Counts {
    published: u64,
    /// Frames that could not be read or converted.
    unusable: u64,
    /// Frames thinned out by `rate_hz` (devices, streams).
    dropped: u64,
    /// Periods a fixed rate fell behind by.
    late: u64,
}

/// How one open source ended.
enum Ended {
    /// A file or directory reached its end.
    End,
    /// A stream or device stopped giving frames.
    Lost(String),
    Stopped,
}

pub(crate) fn run(node: Node, config: Config) -> Result<(), NodeError> {
    let mut output = node.output_for(IMAGE)?;
    let running = node.running_flag();
    let mut counts = Counts::default();
    let result = if config.source.is_network() {
        wait_for_consumer(&output, &config)?;
        stream(&config, &mut output, &running, &mut counts)
    } else {
        // Opened first: a camera that is not there is the first and only line.
        let capture = Capture::open(&config).map_err(NodeError::operator)?;
        tracing::info!("{}: open", config.source);
        wait_for_consumer(&output, &config)?;
        local(capture, &config, &mut output, &running, &mut counts)
    };
    tracing::info!(
        "{}: {} frames published, {} unusable, {} thinned by rate_hz, {} periods late",
        config.source,
        counts.published,
        counts.unusable,
        counts.dropped,
        counts.late
    );
    result
}

/// A file or directory waits for its first subscriber so that no frame is lost; a device or
/// stream is live and waits only as long.
fn wait_for_consumer(output: &Output<Image>, config: &Config) -> Result<(), NodeError> {
    if output.wait_for_consumer(config.wait)? == Barrier::TimedOut {
        tracing::warn!("no subscriber after {:?}; publishing anyway", config.wait);
    }
    Ok(())
}

/// A device, file or directory: a failure to open or read is the operator's end (exit 1, and
/// `restart:` decides); a file's end is a clean one.
fn local(
    mut capture: Capture,
    config: &Config,
    output: &mut Output<Image>,
    running: &RunningFlag,
    counts: &mut Counts,
) -> Result<(), NodeError> {
    let mut pace = Pace::new(config.source.is_finite(), config.period);
    loop {
        match frames(config, &mut capture, &mut pace, output, running, counts)? {
            Ended::Stopped => return Ok(()),
            Ended::End if config.params.looped => {
                capture.rewind().map_err(NodeError::operator)?;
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

/// A network stream: never an exit. Opened and reopened with backoff, one line per change;
/// nothing is published while it is away.
fn stream(
    config: &Config,
    output: &mut Output<Image>,
    running: &RunningFlag,
    counts: &mut Counts,
) -> Result<(), NodeError> {
    let mut backoff = Backoff::default();
    while running.is_running() {
        let mut capture = match Capture::open(config) {
            Ok(capture) => capture,
            Err(CameraError::OpenCv(e)) => return Err(NodeError::operator(e)),
            Err(e) => {
                let failed = backoff.failed(&e.to_string());
                if failed.changed {
                    tracing::warn!("{e}; retrying every ≤ 5 s");
                }
                running.sleep(failed.wait);
                continue;
            }
        };
        if backoff.recovered() {
            tracing::info!("{}: streaming again", config.source);
        } else {
            tracing::info!("{}: streaming", config.source);
        }
        let mut pace = Pace::new(false, config.period);
        match frames(config, &mut capture, &mut pace, output, running, counts)? {
            Ended::Stopped => return Ok(()),
            Ended::End => {
                backoff.lost("the stream ended");
                tracing::warn!("{}: the stream ended; reconnecting", config.source);
            }
            Ended::Lost(reason) => {
                tracing::warn!("{}: {reason}; reconnecting", config.source);
                backoff.lost(&reason);
            }
        }
    }
    Ok(())
}

/// Reads, paces and publishes frames until the source ends, fails or the operator stops.
fn frames(
    config: &Config,
    capture: &mut Capture,
    pace: &mut Pace,
    output: &mut Output<Image>,
    running: &RunningFlag,
    counts: &mut Counts,
) -> Result<Ended, NodeError> {
    let params = &config.params;
    let mut first = true;
    while running.is_running() {
        let grabbed = match capture.next() {
            Ok(Next::Frame(grabbed)) => grabbed,
            Ok(Next::End) if config.source.is_finite() => return Ok(Ended::End),
            Ok(Next::End) => {
                return Ok(Ended::Lost(
                    "no frame (the stream ended, or sent none within read_timeout_s)".into(),
                ))
            }
            Ok(Next::Skip(reason)) => {
                counts.unusable += 1;
                tracing::warn!("{}: skipped {reason}", config.source);
                continue;
            }
            Err(e) => return Ok(Ended::Lost(e.to_string())),
        };
        match pace.admit(grabbed.media_ms, running, &mut counts.late) {
            Admit::Publish => {}
            Admit::Drop => {
                counts.dropped += 1;
                continue;
            }
            Admit::Stopped => return Ok(Ended::Stopped),
        }
        let pixels = match convert(
            &grabbed.mat,
            config.size,
            params.encoding,
            params.jpeg_quality,
        ) {
            Ok(pixels) => pixels,
            Err(e) => {
                counts.unusable += 1;
                if counts.unusable == 1 || counts.unusable.is_power_of_two() {
                    tracing::warn!(
                        "{}: frame not published: {e} ({} so far)",
                        config.source,
                        counts.unusable
                    );
                }
                continue;
            }
        };
        if first {
            tracing::info!(
                "{}: {}×{} {} frames",
                config.source,
                pixels.width,
                pixels.height,
                encoding_name(&pixels.encoding)
            );
            first = false;
        }
        output.send(Image {
            header: Header {
                stamp_ns: grabbed.grab_ns,
                ..Header::default()
            },
            width: pixels.width,
            height: pixels.height,
            encoding: pixels.encoding,
            data: pixels.data.into(),
            ..Image::default()
        })?;
        counts.published += 1;
    }
    Ok(Ended::Stopped)
}

fn encoding_name(encoding: &ImageEncoding) -> &'static str {
    match encoding {
        ImageEncoding::Mono8 => "mono8",
        ImageEncoding::Rgb8 => "rgb8",
        ImageEncoding::Jpeg => "jpeg",
    }
}
