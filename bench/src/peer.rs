//! One side of a benchmark measurement, raw Zenoh or the SDK (hidden `hitl-bench peer`).

use std::{
    process::ExitCode,
    time::{Duration, Instant},
};

use hitl_schemas::Tick;
use hitl_sdk::{
    now_ns,
    wiring::{InputWiring, OutputWiring, Wiring},
    zenoh_config, InputMode, Node, Rate,
};
use zenoh::{handlers::RingChannel, qos::CongestionControl, Wait};

use crate::hop::{Api, Measure, Report, PEER_TIMEOUT};

const KEY: &str = "hitl/bench/peer/tick";
const LATENCY_PERIOD_HZ: f64 = 200.0;
const QUEUE: usize = 1024;

#[derive(Debug, clap::Args)]
pub struct Args {
    #[arg(long)]
    role: String,
    #[arg(long, value_enum)]
    api: Api,
    #[arg(long, value_enum)]
    measure: Measure,
    #[arg(long)]
    size: usize,
    #[arg(long)]
    samples: u64,
    #[arg(long)]
    seconds: f64,
    #[arg(long)]
    port: u16,
}

fn zerr(e: zenoh::Error) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let config = zenoh_config::peer(args.port);
    match (args.role.as_str(), args.api) {
        ("send", Api::Raw) => send_raw(&args, &config),
        ("send", Api::Sdk) => send_sdk(&args, &config),
        ("receive", Api::Raw) => receive_raw(&args, &config),
        ("receive", Api::Sdk) => receive_sdk(&args, &config),
        (role, _) => anyhow::bail!("unknown role '{role}'"),
    }?;
    Ok(ExitCode::SUCCESS)
}

fn payload(size: usize) -> Vec<u8> {
    let mut payload = vec![0u8; size.max(8)];
    payload[..8].copy_from_slice(&now_ns().to_le_bytes());
    payload
}

fn wiring(config: &serde_json::Value, role: &str) -> Wiring {
    let mut wiring = Wiring {
        flow: "bench".into(),
        operator: role.into(),
        inputs: Default::default(),
        outputs: Default::default(),
        params: serde_json::Value::Null,
        zenoh: config.clone(),
    };
    if role == "send" {
        wiring.outputs.insert(
            "tick".into(),
            OutputWiring {
                key: KEY.into(),
                r#type: Some("Tick".into()),
            },
        );
    } else {
        wiring.inputs.insert(
            "tick".into(),
            InputWiring {
                key: KEY.into(),
                r#type: Some("Tick".into()),
                mode: InputMode::Every,
                queue: QUEUE,
            },
        );
    }
    wiring
}

/// Sends until killed by the orchestrator: paced for latency, flat out for throughput.
fn send_loop(measure: Measure, mut send: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<()> {
    let mut rate = Rate::new(LATENCY_PERIOD_HZ).ok_or_else(|| anyhow::anyhow!("bad rate"))?;
    let start = Instant::now();
    while start.elapsed() < PEER_TIMEOUT * 3 {
        send()?;
        if measure == Measure::Latency {
            rate.sleep();
        }
    }
    Ok(())
}

fn send_raw(args: &Args, config: &serde_json::Value) -> anyhow::Result<()> {
    let session = zenoh::open(zenoh_config::to_config(config).map_err(zerr)?)
        .wait()
        .map_err(zerr)?;
    // Same congestion control as the SDK uses for Tick, so both are measured doing the same thing.
    let publisher = session
        .declare_publisher(KEY)
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(zerr)?;
    let deadline = Instant::now() + PEER_TIMEOUT;
    while !publisher.matching_status().wait().map_err(zerr)?.matching() && Instant::now() < deadline
    {
        std::thread::sleep(Duration::from_millis(5));
    }
    send_loop(args.measure, || {
        publisher.put(payload(args.size)).wait().map_err(zerr)
    })
}

fn send_sdk(args: &Args, config: &serde_json::Value) -> anyhow::Result<()> {
    let node = Node::from_wiring(wiring(config, "send"))?;
    let mut output = node.output::<Tick>("tick")?;
    output.wait_for_subscribers(PEER_TIMEOUT)?;
    send_loop(args.measure, || {
        output.send(Tick {
            count: 0,
            payload: payload(args.size).into(),
            ..Tick::default()
        })?;
        Ok(())
    })
}

/// Collects arrivals and prints the [`Report`].
struct Collector {
    measure: Measure,
    samples: u64,
    window: Duration,
    latencies_us: Vec<f64>,
    first: Option<Instant>,
    received: u64,
    bytes: u64,
}

impl Collector {
    fn new(args: &Args) -> Self {
        Collector {
            measure: args.measure,
            samples: args.samples,
            window: Duration::try_from_secs_f64(args.seconds).unwrap_or(Duration::from_secs(3)),
            latencies_us: Vec::new(),
            first: None,
            received: 0,
            bytes: 0,
        }
    }

    /// Records one payload; returns true when the measurement is complete.
    fn record(&mut self, payload: &[u8]) -> bool {
        let now = now_ns();
        let first = *self.first.get_or_insert_with(Instant::now);
        match self.measure {
            Measure::Latency => {
                let sent = payload
                    .get(..8)
                    .and_then(|b| b.try_into().ok())
                    .map_or(now, u64::from_le_bytes);
                self.latencies_us
                    .push(now.saturating_sub(sent) as f64 / 1e3);
                self.latencies_us.len() as u64 >= self.samples
            }
            Measure::Throughput => {
                self.received += 1;
                self.bytes += payload.len() as u64;
                first.elapsed() >= self.window
            }
        }
    }

    fn report(mut self) -> Report {
        self.latencies_us.sort_by(f64::total_cmp);
        let pct = |p: f64| {
            self.latencies_us
                .get(((self.latencies_us.len() as f64 - 1.0) * p).round() as usize)
                .copied()
                .unwrap_or(0.0)
        };
        let elapsed = self.first.map_or(1.0, |f| f.elapsed().as_secs_f64());
        Report {
            p50_us: pct(0.5),
            p99_us: pct(0.99),
            messages_per_s: self.received as f64 / elapsed,
            mb_per_s: self.bytes as f64 / elapsed / 1e6,
            received: self.received.max(self.latencies_us.len() as u64),
        }
    }
}

fn receive_raw(args: &Args, config: &serde_json::Value) -> anyhow::Result<()> {
    let session = zenoh::open(zenoh_config::to_config(config).map_err(zerr)?)
        .wait()
        .map_err(zerr)?;
    let subscriber = session
        .declare_subscriber(KEY)
        // The SDK's `every` queue drops its oldest message when full (a slow operator never
        // stalls Zenoh's threads); a ring of the same depth does the same, where a FIFO would
        // block the network thread and so hold the sender back instead of dropping.
        .with(RingChannel::new(QUEUE))
        .wait()
        .map_err(zerr)?;
    let mut collector = Collector::new(args);
    loop {
        let sample = subscriber
            .recv_timeout(PEER_TIMEOUT)
            .map_err(zerr)?
            .ok_or_else(|| anyhow::anyhow!("no message within {PEER_TIMEOUT:?}"))?;
        if collector.record(&sample.payload().to_bytes()) {
            break;
        }
    }
    println!("{}", serde_json::to_string(&collector.report())?);
    Ok(())
}

fn receive_sdk(args: &Args, config: &serde_json::Value) -> anyhow::Result<()> {
    let node = Node::from_wiring(wiring(config, "receive"))?;
    let mut input = node.input::<Tick>("tick")?;
    let mut collector = Collector::new(args);
    loop {
        let tick = input
            .recv_timeout(PEER_TIMEOUT)?
            .ok_or_else(|| anyhow::anyhow!("no message within {PEER_TIMEOUT:?}"))?;
        if collector.record(&tick.payload) {
            break;
        }
    }
    println!("{}", serde_json::to_string(&collector.report())?);
    Ok(())
}
