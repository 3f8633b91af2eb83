//! The synthetic load of `hitl-bench record` (hidden `hitl-bench record-load`, run by `up` as an operator
//! of the generated flow): a stretch of a recording of the nominal flow ([`super::sample`]),
//! published again over Zenoh, each message as its own type through the SDK (`Output::send`:
//! numbered, stamped now), at `factor` × the recorded pace, the stretch repeated until the
//! window is over. It reports how many it published per output and how far it fell behind.

use std::{
    collections::BTreeMap,
    path::PathBuf,
    process::ExitCode,
    time::{Duration, Instant},
};

use anyhow::Context;
use hitl_schemas::*;
use hitl_sdk::{now_ns, Node, Output};
use serde::{Deserialize, Serialize};

use hitl_recording::decode::{with_type, Attachments, Recorded, Visit};

use super::sample::{self, Channel, Sample};
use crate::flows;

/// How long the load waits for the recorder to subscribe to each output.
const SUBSCRIBERS_WITHIN: Duration = Duration::from_secs(30);

/// The types the load can publish again from their recorded form.
pub const REPLAYED: &[&str] = &[
    "Image",
    "Imu",
    "Pose",
    "Gaze",
    "FilteredGaze",
    "VehicleState",
    "VehicleCommand",
    "TagDetections",
    "Features",
    "PolicyAction",
    "PolicyInfo",
    "HumanInput",
    "TaskStatus",
    "EpisodeEvent",
    "ControlTick",
    "Tick",
];

#[derive(Debug, clap::Args)]
pub struct LoadArgs {
    /// The MCAP file to take the stretch from.
    #[arg(long)]
    sample: PathBuf,
    #[arg(long)]
    span_s: f64,
    #[arg(long)]
    factor: f64,
    #[arg(long)]
    seconds: f64,
    #[arg(long)]
    report: PathBuf,
}

/// What the load did.
#[derive(Debug, Default, Serialize, Deserialize)]
pub struct LoadReport {
    /// Messages published per output.
    pub published: BTreeMap<String, u64>,
    /// When sending began and ended (CLOCK_REALTIME, ns).
    pub started_ns: u64,
    pub ended_ns: u64,
    /// The latest a message went out after it was due, ms.
    pub late_max_ms: f64,
}

/// One output and the recorded messages it sends again, in recorded order.
trait Replay {
    fn send(&mut self, index: usize) -> anyhow::Result<()>;
    /// Whether something subscribed within `timeout`.
    fn subscribed(&self, timeout: Duration) -> anyhow::Result<bool>;
}

struct Typed<M> {
    output: Output<M>,
    messages: Vec<M>,
}

impl<M: Message + Clone> Replay for Typed<M> {
    fn send(&mut self, index: usize) -> anyhow::Result<()> {
        let Some(message) = self.messages.get(index) else {
            return Ok(());
        };
        let mut message = message.clone();
        // Stamped anew by `send`; the seq is the output's own.
        message.header_mut().stamp_ns = 0;
        self.output.send(message)?;
        Ok(())
    }

    fn subscribed(&self, timeout: Duration) -> anyhow::Result<bool> {
        Ok(self.output.wait_for_subscribers(timeout)?)
    }
}

pub fn run(args: LoadArgs) -> anyhow::Result<ExitCode> {
    let node = Node::from_env()?;
    let span_ns = (args.span_s * 1e9) as u64;
    let sample = sample::read(&args.sample, span_ns, |t| REPLAYED.contains(&t))?;
    let (mut replays, schedule) = build(&node, &sample)?;
    anyhow::ensure!(
        args.factor > 0.0 && args.seconds > 0.0,
        "--factor and --seconds must be positive"
    );
    let window = Duration::try_from_secs_f64(args.seconds)?;
    let mut published = vec![0u64; sample.channels.len()];
    let mut late_max = Duration::ZERO;
    let started_ns = now_ns();
    let start = Instant::now();
    let (mut lap, mut next) = (0u64, 0usize);
    while node.is_running() {
        let Some(&(offset_ns, channel, index)) = schedule.get(next) else {
            break;
        };
        let due_ns =
            (lap.saturating_mul(sample.span_ns).saturating_add(offset_ns)) as f64 / args.factor;
        let due = Duration::from_nanos(due_ns as u64);
        if due >= window {
            break;
        }
        let now = start.elapsed();
        if due > now {
            std::thread::sleep(due - now);
        } else {
            late_max = late_max.max(now - due);
        }
        if let Some(replay) = replays.get_mut(channel) {
            replay.send(index)?;
            published[channel] += 1;
        }
        next += 1;
        if next == schedule.len() {
            (lap, next) = (lap + 1, 0);
        }
    }
    let report = LoadReport {
        published: sample
            .channels
            .iter()
            .zip(published)
            .map(|(c, n)| (c.output.clone(), n))
            .collect(),
        started_ns,
        ended_ns: now_ns(),
        late_max_ms: late_max.as_secs_f64() * 1e3,
    };
    flows::write_report(&args.report, &report)?;
    Ok(ExitCode::SUCCESS)
}

type Schedule = Vec<(u64, usize, usize)>;

/// One replay per channel, and the schedule: (offset, channel, index within the channel).
fn build(node: &Node, sample: &Sample) -> anyhow::Result<(Vec<Box<dyn Replay>>, Schedule)> {
    let mut per_channel: Vec<Vec<&[u8]>> = vec![Vec::new(); sample.channels.len()];
    let mut schedule = Vec::with_capacity(sample.messages.len());
    for m in &sample.messages {
        let list = &mut per_channel[m.channel];
        schedule.push((m.offset_ns, m.channel, list.len()));
        list.push(&m.data);
    }
    let mut replays = Vec::new();
    for (channel, recorded) in sample.channels.iter().zip(per_channel) {
        let replay = replay(node, channel, &recorded)
            .with_context(|| format!("{}: {}", sample.file.display(), channel.topic))?;
        replays.push(replay);
    }
    // Only once every output has its subscriber: what is sent before would be lost unseen.
    let deadline = Instant::now() + SUBSCRIBERS_WITHIN;
    for (channel, replay) in sample.channels.iter().zip(&replays) {
        let left = deadline.saturating_duration_since(Instant::now());
        anyhow::ensure!(
            replay.subscribed(left)?,
            "nothing subscribed to output '{}' within {SUBSCRIBERS_WITHIN:?} (is the recorder running?)",
            channel.output
        );
    }
    Ok((replays, schedule))
}

fn replay(node: &Node, channel: &Channel, recorded: &[&[u8]]) -> anyhow::Result<Box<dyn Replay>> {
    /// Decodes every recorded message of the channel's type (the recording crate's catalogue
    /// and recorded forms) and declares its output.
    struct Declare<'a> {
        node: &'a Node,
        channel: &'a Channel,
        recorded: &'a [&'a [u8]],
    }
    impl Visit for Declare<'_> {
        type Out = anyhow::Result<Box<dyn Replay>>;
        fn visit<M: Recorded>(self) -> Self::Out {
            let attachments = Attachments::new();
            let messages = self
                .recorded
                .iter()
                .map(|data| {
                    M::from_recorded(data, &attachments).map_err(|e| anyhow::anyhow!("{}", e.0))
                })
                .collect::<anyhow::Result<Vec<M>>>()?;
            Ok(Box::new(Typed {
                output: self.node.output::<M>(&self.channel.output)?,
                messages,
            }))
        }
    }
    let declare = Declare {
        node,
        channel,
        recorded,
    };
    match channel.type_name.as_str() {
        // A model travels as an attachment the load does not carry.
        "ModelFile" => anyhow::bail!("the load cannot publish ModelFile again"),
        name => with_type(name, declare)
            .unwrap_or_else(|| anyhow::bail!("the load cannot publish {name} again")),
    }
}
