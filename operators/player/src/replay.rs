//! The replay itself: one file at a time, each message out at its scheduled time on the output
//! it was recorded from, its stamp moved to now; what cannot be decoded is counted and warned
//! about, and the replay goes on.

use std::{
    collections::HashMap,
    path::PathBuf,
    time::{Duration, Instant},
};

use hitl_recording::decode::{with_type, Attachments, BadMessage, Recorded, Visit};
use hitl_sdk::{now_ns, Barrier, Node, NodeError, Output};

use crate::schedule;

/// One output's publisher, whatever its type.
trait Publish {
    fn wait_for_consumer(&self, bound: Duration) -> Result<Barrier, NodeError>;
    fn publish(
        &mut self,
        data: &[u8],
        attachments: &Attachments,
        shift: &dyn Fn(u64) -> u64,
    ) -> Result<(), Failure>;
}

enum Failure {
    Bad(BadMessage),
    Node(NodeError),
}

struct Typed<M>(Output<M>);

impl<M: Recorded> Publish for Typed<M> {
    fn wait_for_consumer(&self, bound: Duration) -> Result<Barrier, NodeError> {
        self.0.wait_for_consumer(bound)
    }

    fn publish(
        &mut self,
        data: &[u8],
        attachments: &Attachments,
        shift: &dyn Fn(u64) -> u64,
    ) -> Result<(), Failure> {
        let mut message = M::from_recorded(data, attachments).map_err(Failure::Bad)?;
        message.shift_times(shift);
        let header = message.header_mut();
        header.stamp_ns = shift(header.stamp_ns);
        header.seq = 0; // the SDK numbers what this operator sends
        self.0.send(message).map(drop).map_err(Failure::Node)
    }
}

struct Declare<'a>(&'a Node, &'a str);

impl Visit for Declare<'_> {
    type Out = Result<Box<dyn Publish>, NodeError>;
    fn visit<M: Recorded>(self) -> Self::Out {
        Ok(Box::new(Typed(self.0.output::<M>(self.1)?)))
    }
}

/// One output being replayed.
struct Replayed {
    name: String,
    publisher: Box<dyn Publish>,
    sent: u64,
    bad: u64,
}

/// How the replay starts: each output waits at most `wait` for a subscriber, then all of them
/// `lead_in` more.
pub struct Start {
    pub wait: Duration,
    pub lead_in: Duration,
}

/// Replays `files` on the node's outputs, each from `/<from>/<output>`.
pub fn run(
    node: &Node,
    files: &[PathBuf],
    from: &str,
    speed: f64,
    start: Start,
) -> Result<(), NodeError> {
    let mut outputs = Vec::new();
    let mut topics = HashMap::new();
    for (name, wiring) in &node.wiring().outputs {
        let ty = wiring.r#type.as_deref().unwrap_or_default();
        let Some(publisher) = with_type(ty, Declare(node, name)) else {
            return Err(NodeError::operator(crate::PlayerError::UnknownType {
                output: name.clone(),
                type_name: ty.into(),
            }));
        };
        topics.insert(format!("/{from}/{name}"), outputs.len());
        outputs.push(Replayed {
            name: name.clone(),
            publisher: publisher?,
            sent: 0,
            bad: 0,
        });
    }
    wait_for_listeners(node, &outputs, start)?;
    let started = Instant::now();
    let start_ns = now_ns();
    let mut file_start = 0u64;
    let mut played = 0usize;
    for file in files {
        if !node.is_running() {
            break;
        }
        let bytes = match std::fs::read(file) {
            Ok(bytes) => bytes,
            Err(e) => {
                tracing::warn!("{}: cannot read it ({e}); skipped", file.display());
                continue;
            }
        };
        let content = hitl_recording::read::content(&bytes, &topics);
        drop(bytes);
        if let Some(damage) = &content.damage {
            tracing::warn!(
                "{}: read up to the damage ({damage}); {} messages of it replayed (`hitl-flow recover` repairs the file)",
                file.display(),
                content.messages.len()
            );
        }
        played += 1;
        let Some((first_log, last_log)) = content.span else {
            continue;
        };
        let shift =
            |stamp: u64| schedule::shift_stamp(stamp, first_log, file_start, speed, start_ns);
        for (log_time, index, data) in &content.messages {
            let at = schedule::send_at(*log_time, first_log, file_start, speed);
            if !sleep_until(node, started, at) {
                break;
            }
            let output = &mut outputs[*index];
            match output.publisher.publish(data, &content.attachments, &shift) {
                Ok(()) => output.sent += 1,
                Err(Failure::Bad(why)) => {
                    output.bad += 1;
                    if output.bad <= 3 || output.bad.is_power_of_two() {
                        tracing::warn!(
                            "{}: a message of /{from}/{} not replayed: {why} ({} such so far)",
                            file.display(),
                            output.name,
                            output.bad
                        );
                    }
                }
                Err(Failure::Node(e)) => return Err(e),
            }
        }
        file_start = schedule::send_at(last_log, first_log, file_start, speed);
        // Every player of the recording ends together: at the end of the file's span.
        sleep_until(node, started, file_start);
    }
    tracing::info!("{}", summary(&outputs, played, started.elapsed(), speed));
    Ok(())
}

/// Waits until every output has a subscriber (at most `start.wait` each), then
/// `start.lead_in`, so that what started with the flow is listening before the first message.
fn wait_for_listeners(node: &Node, outputs: &[Replayed], start: Start) -> Result<(), NodeError> {
    for output in outputs {
        match output.publisher.wait_for_consumer(start.wait)? {
            Barrier::Consumer => {}
            Barrier::TimedOut => tracing::warn!(
                "nobody subscribes to output '{}' after {:?}; replaying anyway",
                output.name,
                start.wait
            ),
            Barrier::Shutdown => return Ok(()),
        }
    }
    let due = Instant::now() + start.lead_in;
    while node.is_running() && Instant::now() < due {
        std::thread::sleep((due - Instant::now()).min(Duration::from_millis(100)));
    }
    Ok(())
}

/// Sleeps until `at` ns after `started`, in short slices so a stop request is seen; false if
/// the flow is stopping.
fn sleep_until(node: &Node, started: Instant, at: u64) -> bool {
    let due = started + Duration::from_nanos(at);
    loop {
        if !node.is_running() {
            return false;
        }
        let now = Instant::now();
        if now >= due {
            return true;
        }
        std::thread::sleep((due - now).min(Duration::from_millis(100)));
    }
}

/// `replayed 612 messages (image 600, pose 12) from 3 file(s) in 20.1 s at speed 1`, and what
/// was not replayed (`; 2 not replayed (image 2)`).
fn summary(outputs: &[Replayed], files: usize, took: Duration, speed: f64) -> String {
    let sent: u64 = outputs.iter().map(|o| o.sent).sum();
    let bad: u64 = outputs.iter().map(|o| o.bad).sum();
    let per = |count: fn(&Replayed) -> u64, all: bool| {
        let mut named: Vec<String> = outputs
            .iter()
            .filter(|o| all || count(o) > 0)
            .map(|o| format!("{} {}", o.name, count(o)))
            .collect();
        named.sort();
        named.join(", ")
    };
    let mut line = format!(
        "replayed {sent} messages ({}) from {files} file(s) in {:.1} s at speed {speed}",
        per(|o| o.sent, true),
        took.as_secs_f64()
    );
    if bad > 0 {
        line.push_str(&format!("; {bad} not replayed ({})", per(|o| o.bad, false)));
    }
    line
}
