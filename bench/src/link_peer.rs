//! One side of a `hitl-bench link` measurement (hidden `hitl-bench link-peer`), run inside a network
//! namespace: the ground station's sender or the vehicle's receiver, raw Zenoh or the SDK, on
//! the session configuration `hitl-bench link` wrote for the link under test.
//!
//! The SDK side is what a flow does: the sender is the arbiter's `command` output
//! (`Output<VehicleCommand>`, which stamps each message as it sends it), the receiver the
//! vehicle driver's `command` input (latest mode, read by `node.events()`, as the sim does).
//! The raw side publishes the same number of bytes, with the send time (CLOCK_REALTIME, ns) in
//! the first 8, on the same key with the same QoS. The receiver prints `ready` once subscribed,
//! then one JSON line, [`Arrivals`].

use std::{
    path::PathBuf,
    process::ExitCode,
    time::{Duration, Instant},
};

use anyhow::Context;
use hitl_schemas::{ControlSource, FlightMode, Header, Message, VehicleCommand, Velocity};
use hitl_sdk::{
    keys, now_ns,
    wiring::{InputWiring, OutputWiring, Wiring},
    zenoh_config, InputMode, Node, Rate,
};
use serde::{Deserialize, Serialize};
use zenoh::{
    handlers::FifoChannel,
    qos::{CongestionControl, Priority},
    Wait,
};

use crate::{
    hop::{Api, PEER_TIMEOUT},
    stats::us,
};

pub const FLOW: &str = "bench-link";
/// The ground station's operator and the vehicle's, as in the shipped flows.
pub const SENDER: &str = "arbiter";
pub const RECEIVER: &str = "sim";
const PORT: &str = "command";
/// The queue a flow gives an input (and raw Zenoh's FIFO the same).
const QUEUE: usize = 1024;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Role {
    Send,
    Receive,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long, value_enum)]
    role: Role,
    #[arg(long, value_enum)]
    api: Api,
    /// The session's Zenoh configuration (JSON), as `hitl-bench link` made it for this link.
    #[arg(long)]
    config: PathBuf,
    /// Commands per second (sender).
    #[arg(long, default_value_t = 50.0)]
    rate_hz: f64,
    /// Arrivals measured (receiver), after `warmup`.
    #[arg(long, default_value_t = 500)]
    samples: usize,
    /// Arrivals dropped first (receiver), while the link settles.
    #[arg(long, default_value_t = 25)]
    warmup: usize,
}

/// What the receiver reports: one-way latency of each measured arrival, in µs.
#[derive(Debug, Serialize, Deserialize)]
pub struct Arrivals {
    pub latencies_us: Vec<f64>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("cannot read {}", args.config.display()))?;
    let config: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{}: not JSON", args.config.display()))?;
    match (args.role, args.api) {
        (Role::Send, Api::Raw) => send_raw(&args, &config),
        (Role::Send, Api::Sdk) => send_sdk(&args, &config),
        (Role::Receive, Api::Raw) => receive_raw(&args, &config),
        (Role::Receive, Api::Sdk) => receive_sdk(&args, &config),
    }?;
    Ok(ExitCode::SUCCESS)
}

fn key() -> String {
    keys::data(FLOW, SENDER, PORT)
}

fn zerr(e: zenoh::Error) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// A command as the arbiter sends one while the policy flies (the SDK stamps and numbers it).
pub fn command() -> VehicleCommand {
    VehicleCommand {
        header: Header::default(),
        mode: FlightMode::Velocity,
        velocity: Velocity {
            vx_m_s: 0.812_345,
            vy_m_s: -0.123_456,
            vz_m_s: 0.031_25,
            yaw_rate_rad_s: 0.254_321,
        },
        source: ControlSource::Policy,
        chain: Default::default(),
    }
}

/// The size of an encoded command once stamped and numbered: what raw Zenoh sends too.
pub fn command_size() -> anyhow::Result<usize> {
    let mut stamped = command();
    stamped.header.seq = 123_456;
    stamped.header.stamp_ns = now_ns();
    Ok(hitl_schemas::encode(&stamped)?.len())
}

/// What [`send_loop`] drives: raw Zenoh's publisher or the SDK's output.
trait Commander {
    fn send(&mut self) -> anyhow::Result<()>;
    /// False once no subscriber matches any more (or the SDK was asked to stop).
    fn heard(&self) -> anyhow::Result<bool>;
}

/// Sends until killed by `hitl-bench link`, or until the receiver is gone (checked once a second:
/// `hitl-bench link` itself may have been stopped without it).
fn send_loop(args: &Args, commander: &mut impl Commander) -> anyhow::Result<()> {
    let mut rate = Rate::new(args.rate_hz)
        .ok_or_else(|| anyhow::anyhow!("--rate-hz {} is not a rate", args.rate_hz))?;
    let mut checked = Instant::now();
    loop {
        commander.send()?;
        if checked.elapsed() >= Duration::from_secs(1) {
            if !commander.heard()? {
                return Ok(());
            }
            checked = Instant::now();
        }
        rate.sleep();
    }
}

fn wiring(config: &serde_json::Value, role: Role) -> Wiring {
    let r#type = Some(VehicleCommand::TYPE_NAME.to_owned());
    let mut wiring = Wiring {
        flow: FLOW.into(),
        operator: (if role == Role::Send { SENDER } else { RECEIVER }).into(),
        inputs: Default::default(),
        outputs: Default::default(),
        params: serde_json::Value::Null,
        zenoh: config.clone(),
    };
    if role == Role::Send {
        let output = OutputWiring { key: key(), r#type };
        wiring.outputs.insert(PORT.into(), output);
    } else {
        let input = InputWiring {
            key: key(),
            r#type,
            mode: InputMode::Latest,
            queue: QUEUE,
        };
        wiring.inputs.insert(PORT.into(), input);
    }
    wiring
}

struct RawCommander {
    publisher: zenoh::pubsub::Publisher<'static>,
    size: usize,
}

impl Commander for RawCommander {
    fn send(&mut self) -> anyhow::Result<()> {
        let mut payload = vec![0u8; self.size.max(8)];
        payload[..8].copy_from_slice(&now_ns().to_le_bytes());
        self.publisher.put(payload).wait().map_err(zerr)
    }

    fn heard(&self) -> anyhow::Result<bool> {
        Ok(self
            .publisher
            .matching_status()
            .wait()
            .map_err(zerr)?
            .matching())
    }
}

fn send_raw(args: &Args, config: &serde_json::Value) -> anyhow::Result<()> {
    let session = zenoh::open(zenoh_config::to_config(config).map_err(zerr)?)
        .wait()
        .map_err(zerr)?;
    // The QoS the SDK gives a control message (VehicleCommand), so both do the same thing.
    let publisher = session
        .declare_publisher(key())
        .priority(Priority::InteractiveHigh)
        .congestion_control(CongestionControl::Block)
        .express(true)
        .wait()
        .map_err(zerr)?;
    let mut commander = RawCommander {
        publisher,
        size: command_size()?,
    };
    let deadline = Instant::now() + PEER_TIMEOUT;
    while !commander.heard()? {
        anyhow::ensure!(
            Instant::now() < deadline,
            "no subscriber matched within {PEER_TIMEOUT:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    send_loop(args, &mut commander)
}

struct SdkCommander {
    node: Node,
    output: hitl_sdk::Output<VehicleCommand>,
}

impl Commander for SdkCommander {
    fn send(&mut self) -> anyhow::Result<()> {
        self.output.send(command())?;
        Ok(())
    }

    fn heard(&self) -> anyhow::Result<bool> {
        // The SDK turns SIGINT and SIGTERM into a shutdown request.
        Ok(self.node.is_running() && self.output.wait_for_subscribers(Duration::ZERO)?)
    }
}

fn send_sdk(args: &Args, config: &serde_json::Value) -> anyhow::Result<()> {
    let node = Node::from_wiring(wiring(config, Role::Send))?;
    let output = node.output::<VehicleCommand>(PORT)?;
    anyhow::ensure!(
        output.wait_for_subscribers(PEER_TIMEOUT)?,
        "no subscriber matched within {PEER_TIMEOUT:?}"
    );
    send_loop(args, &mut SdkCommander { node, output })
}

/// Counts arrivals: the first `warmup` are dropped, then `samples` are kept.
struct Collector {
    warmup: usize,
    seen: usize,
    latencies_us: Vec<f64>,
}

impl Collector {
    fn new(args: &Args) -> Collector {
        Collector {
            warmup: args.warmup,
            seen: 0,
            latencies_us: Vec::with_capacity(args.samples),
        }
    }

    fn arrived(&mut self, sent_ns: u64, now: u64, samples: usize) -> bool {
        self.seen += 1;
        if self.seen > self.warmup {
            self.latencies_us.push(us(now, sent_ns));
        }
        self.latencies_us.len() >= samples
    }

    fn print(self) -> anyhow::Result<()> {
        let arrivals = Arrivals {
            latencies_us: self.latencies_us,
        };
        println!("{}", serde_json::to_string(&arrivals)?);
        Ok(())
    }
}

fn ready() {
    println!("ready");
}

fn receive_raw(args: &Args, config: &serde_json::Value) -> anyhow::Result<()> {
    let session = zenoh::open(zenoh_config::to_config(config).map_err(zerr)?)
        .wait()
        .map_err(zerr)?;
    let subscriber = session
        .declare_subscriber(key())
        .with(FifoChannel::new(QUEUE))
        .wait()
        .map_err(zerr)?;
    ready();
    let mut collector = Collector::new(args);
    loop {
        let sample = subscriber
            .recv_timeout(PEER_TIMEOUT)
            .map_err(zerr)?
            .ok_or_else(|| anyhow::anyhow!("no command within {PEER_TIMEOUT:?}"))?;
        let now = now_ns();
        let payload = sample.payload().to_bytes();
        let sent = payload
            .get(..8)
            .and_then(|b| b.try_into().ok())
            .map(u64::from_le_bytes)
            .ok_or_else(|| anyhow::anyhow!("a payload of {} bytes, no stamp", payload.len()))?;
        if collector.arrived(sent, now, args.samples) {
            break;
        }
    }
    collector.print()
}

fn receive_sdk(args: &Args, config: &serde_json::Value) -> anyhow::Result<()> {
    let node = Node::from_wiring(wiring(config, Role::Receive))?;
    let mut events = node.events::<VehicleCommand>();
    events.input(PORT, |command: VehicleCommand| command)?;
    ready();
    let mut collector = Collector::new(args);
    loop {
        let event = events.next_timeout(PEER_TIMEOUT).ok_or_else(|| {
            if node.is_running() {
                anyhow::anyhow!("no command within {PEER_TIMEOUT:?}")
            } else {
                anyhow::anyhow!("stopped before all commands arrived")
            }
        })?;
        let now = now_ns();
        if collector.arrived(event.value.header.stamp_ns, now, args.samples) {
            break;
        }
    }
    collector.print()
}
