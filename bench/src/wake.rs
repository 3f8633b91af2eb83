//! `hitl-bench wake`: how soon the receiving operator's code runs after a message is
//! published, with the SDK's event loop ([`hitl_sdk::Events`]) against a bare blocking
//! receive, same payload, same run, two processes.
//!
//! One sender publishes a `Tick` every 4–6 ms (jittered, so arrivals do not lock to a timer's
//! phase); `Output::send` stamps it just before encoding. The receiver, one Zenoh session for
//! all, takes turns round by round: *bare* — a raw Zenoh subscriber with a FIFO handler and a
//! blocking receive, then the same decode the SDK does; *events* — `node.events()` with that one
//! input; *events, busy* — the same plus three idle inputs and a 50 Hz timer. Each round
//! declares its own subscriber and drops it at the end, so only one receiver is ever woken.
//! Latency: the receiving code's `now_ns()` − the message's stamp.

use std::{
    process::{Command, ExitCode, Stdio},
    time::{Duration, Instant},
};

use anyhow::Context;
use hitl_schemas::Tick;
use hitl_sdk::{
    now_ns,
    wiring::{InputWiring, OutputWiring, Wiring},
    zenoh_config, InputMode, Node,
};
use serde::{Deserialize, Serialize};
use zenoh::{handlers::FifoChannel, Wait};

use crate::{
    hop::PEER_TIMEOUT,
    stats::{mark, us, Summary},
};

const FLOW: &str = "bench-wake";
const KEY: &str = "hitl/bench-wake/sender/tick";
/// Inputs nobody publishes on, for the busy receiver.
const IDLE: [&str; 3] = ["idle_a", "idle_b", "idle_c"];
const QUEUE: usize = 1024;
/// Messages dropped at the start of each round, while the new subscription reaches the sender.
const WARMUP: usize = 20;
/// The busy receiver's timer.
const TIMER_PERIOD: Duration = Duration::from_millis(20);
/// The ratio events/bare the event loop must stay within (docs/benchmarks.md).
const BUDGET: f64 = 1.1;

/// Wake-up latency of the SDK's event loop against a bare blocking Zenoh receive.
///
/// Two processes: a sender and a receiver that alternates, round by round, between a raw
/// subscriber with a blocking `recv`, `node.events()` with one input, and `node.events()` with
/// three more idle inputs and a 50 Hz timer. Prints p50/p99 and the ratios events/bare.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Rounds per receiver (the three alternate, round by round).
    #[arg(long, default_value_t = 20)]
    rounds: usize,
    /// Messages measured per round.
    #[arg(long, default_value_t = 150)]
    samples: usize,
    /// Bytes of payload in each Tick.
    #[arg(long, default_value_t = 64)]
    size: usize,
    /// Router port for the benchmark's own processes.
    #[arg(long, default_value_t = 7463)]
    port: u16,
}

/// One side of `hitl-bench wake` (hidden `hitl-bench wake-peer`).
#[derive(Debug, clap::Args)]
pub struct PeerArgs {
    #[arg(long, value_enum)]
    role: Role,
    #[arg(long)]
    rounds: usize,
    #[arg(long)]
    samples: usize,
    #[arg(long)]
    size: usize,
    #[arg(long)]
    port: u16,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Role {
    Send,
    Receive,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Receiver {
    Bare,
    Events,
    EventsBusy,
}

impl Receiver {
    const ALL: [Receiver; 3] = [Receiver::Bare, Receiver::Events, Receiver::EventsBusy];

    fn label(self) -> &'static str {
        match self {
            Receiver::Bare => "bare: Zenoh FIFO subscriber, blocking `recv`",
            Receiver::Events => "`node.events()`, 1 input",
            Receiver::EventsBusy => "`node.events()`, 1 input + 3 idle inputs + 50 Hz timer",
        }
    }
}

/// What the receiver prints (one JSON line): per receiver, every round's samples in µs.
#[derive(Debug, Default, Serialize, Deserialize)]
struct Report {
    rounds: Vec<Round>,
}

#[derive(Debug, Serialize, Deserialize)]
struct Round {
    receiver: Receiver,
    latencies_us: Vec<f64>,
}

impl Report {
    fn pooled(&self, receiver: Receiver) -> Summary {
        let all: Vec<f64> = self
            .rounds
            .iter()
            .filter(|r| r.receiver == receiver)
            .flat_map(|r| r.latencies_us.iter().copied())
            .collect();
        Summary::of(&all)
    }

    fn per_round(&self, receiver: Receiver) -> Vec<Summary> {
        self.rounds
            .iter()
            .filter(|r| r.receiver == receiver)
            .map(|r| Summary::of(&r.latencies_us))
            .collect()
    }
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-flow -p hitl-bench` and run `target/release/hitl-bench wake`.");
    }
    anyhow::ensure!(
        args.rounds > 0 && args.samples > 0,
        "--rounds and --samples must be positive"
    );
    let _router = hitl_launch::up::host_router(args.port)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .ok_or_else(|| anyhow::anyhow!("port {} is taken; pass --port", args.port))?;
    let report = measure(&args)?;
    let bare = report.pooled(Receiver::Bare);
    println!("| receiver | p50 (µs) | p99 (µs) | p50 / bare | p99 / bare | budget ≤ {BUDGET} |");
    println!("|---|---|---|---|---|---|");
    for receiver in Receiver::ALL {
        let s = report.pooled(receiver);
        let (r50, r99) = (s.p50 / bare.p50, s.p99 / bare.p99);
        let budget = if receiver == Receiver::Bare {
            "anchor".to_owned()
        } else {
            mark(r50 <= BUDGET && r99 <= BUDGET).to_owned()
        };
        println!(
            "| {} | {:.1} | {:.1} | {r50:.2} | {r99:.2} | {budget} |",
            receiver.label(),
            s.p50,
            s.p99,
        );
    }
    println!();
    println!(
        "Per round, p50 / p99 in µs ({} samples per round, {}-byte payload):",
        args.samples, args.size
    );
    println!();
    println!("| round | bare | events | events/bare | events, busy | busy/bare |");
    println!("|---|---|---|---|---|---|");
    let rounds = Receiver::ALL.map(|r| report.per_round(r));
    for index in 0..args.rounds {
        let at = |r: usize| rounds[r].get(index).copied().unwrap_or_default();
        let (b, e, busy) = (at(0), at(1), at(2));
        println!(
            "| {} | {:.0} / {:.0} | {:.0} / {:.0} | {:.2} / {:.2} | {:.0} / {:.0} | {:.2} / {:.2} |",
            index + 1,
            b.p50,
            b.p99,
            e.p50,
            e.p99,
            e.p50 / b.p50,
            e.p99 / b.p99,
            busy.p50,
            busy.p99,
            busy.p50 / b.p50,
            busy.p99 / b.p99,
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A receiver and a sender process; the receiver's report.
fn measure(args: &Args) -> anyhow::Result<Report> {
    let exe = crate::exe::bench()?;
    let peer = |role: &str| {
        let mut command = Command::new(&exe);
        command.args(["wake-peer", "--role", role]);
        command.args(["--rounds", &args.rounds.to_string()]);
        command.args(["--samples", &args.samples.to_string()]);
        command.args(["--size", &args.size.to_string()]);
        command.args(["--port", &args.port.to_string()]);
        command
    };
    let receiver = peer("receive")
        .stdout(Stdio::piped())
        .spawn()
        .context("cannot start the receiving peer")?;
    let mut sender = peer("send")
        .stdout(Stdio::null())
        .spawn()
        .context("cannot start the sending peer")?;
    let output = receiver.wait_with_output();
    let _ = sender.kill();
    let _ = sender.wait();
    let output = output?;
    anyhow::ensure!(
        output.status.success(),
        "receiving peer failed ({})",
        output.status
    );
    let line = String::from_utf8_lossy(&output.stdout);
    serde_json::from_str(line.trim())
        .with_context(|| format!("bad report from the receiving peer: {line}"))
}

pub fn peer(args: PeerArgs) -> anyhow::Result<ExitCode> {
    let config = zenoh_config::peer(args.port);
    match args.role {
        Role::Send => send(&args, &config)?,
        Role::Receive => {
            let report = receive(&args, &config)?;
            println!("{}", serde_json::to_string(&report)?);
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn wiring(config: &serde_json::Value, role: Role) -> Wiring {
    let mut wiring = Wiring {
        flow: FLOW.into(),
        operator: if role == Role::Send {
            "sender"
        } else {
            "receiver"
        }
        .into(),
        inputs: Default::default(),
        outputs: Default::default(),
        params: serde_json::Value::Null,
        zenoh: config.clone(),
    };
    let tick = Some("Tick".to_owned());
    match role {
        Role::Send => {
            wiring.outputs.insert(
                "tick".into(),
                OutputWiring {
                    key: KEY.into(),
                    r#type: tick,
                },
            );
        }
        Role::Receive => {
            let keys = std::iter::once(("tick".to_owned(), KEY.to_owned())).chain(
                IDLE.iter()
                    .map(|name| ((*name).to_owned(), format!("hitl/{FLOW}/nobody/{name}"))),
            );
            for (name, key) in keys {
                wiring.inputs.insert(
                    name,
                    InputWiring {
                        key,
                        r#type: tick.clone(),
                        mode: InputMode::Every,
                        queue: QUEUE,
                    },
                );
            }
        }
    }
    wiring
}

/// Publishes until killed (or, as a backstop, well after the receiver must have finished).
fn send(args: &PeerArgs, config: &serde_json::Value) -> anyhow::Result<()> {
    let node = Node::from_wiring(wiring(config, Role::Send))?;
    let mut output = node.output::<Tick>("tick")?;
    anyhow::ensure!(
        output.wait_for_subscribers(PEER_TIMEOUT)?,
        "no receiver within {PEER_TIMEOUT:?}"
    );
    let messages = args
        .rounds
        .saturating_mul(Receiver::ALL.len())
        .saturating_mul(args.samples.saturating_add(WARMUP * 2));
    let backstop =
        Duration::from_millis(6) * u32::try_from(messages).unwrap_or(u32::MAX) + PEER_TIMEOUT * 3;
    let started = Instant::now();
    let mut jitter = Jitter(0x9e37_79b9_7f4a_7c15);
    let payload = vec![0u8; args.size];
    while node.is_running() && started.elapsed() < backstop {
        output.send(Tick {
            count: 0,
            payload: payload.clone().into(),
            ..Tick::default()
        })?;
        std::thread::sleep(Duration::from_micros(4000 + jitter.below(2000)));
    }
    Ok(())
}

/// A small deterministic pseudo-random sequence (xorshift64), for pacing.
pub(super) struct Jitter(pub u64);

impl Jitter {
    /// The next value in `0..bound`.
    pub fn below(&mut self, bound: u64) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x % bound.max(1)
    }
}

fn receive(args: &PeerArgs, config: &serde_json::Value) -> anyhow::Result<Report> {
    let node = Node::from_wiring(wiring(config, Role::Receive))?;
    let mut report = Report::default();
    for round in 0..args.rounds {
        // Each round starts with another receiver, so none always follows the same one.
        for offset in 0..Receiver::ALL.len() {
            let receiver = Receiver::ALL[(round + offset) % Receiver::ALL.len()];
            let latencies_us = match receiver {
                Receiver::Bare => bare(&node, args.samples)?,
                Receiver::Events => events(&node, args.samples, false)?,
                Receiver::EventsBusy => events(&node, args.samples, true)?,
            };
            report.rounds.push(Round {
                receiver,
                latencies_us,
            });
        }
    }
    Ok(report)
}

/// A raw subscriber on the node's own session, blocking receive, the SDK's decode.
fn bare(node: &Node, samples: usize) -> anyhow::Result<Vec<f64>> {
    let subscriber = node
        .session()
        .declare_subscriber(KEY)
        .with(FifoChannel::new(QUEUE))
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut latencies = Vec::with_capacity(samples);
    let mut seen = 0;
    while latencies.len() < samples {
        let sample = subscriber
            .recv_timeout(PEER_TIMEOUT)
            .map_err(|e| anyhow::anyhow!("{e}"))?
            .ok_or_else(|| anyhow::anyhow!("no message within {PEER_TIMEOUT:?}"))?;
        let tick: Tick = hitl_schemas::decode(&sample.payload().to_bytes())?;
        let now = now_ns();
        seen += 1;
        if seen > WARMUP {
            latencies.push(us(now, tick.header.stamp_ns));
        }
    }
    subscriber
        .undeclare()
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(latencies)
}

enum Ev {
    Tick(Tick),
    Idle,
    Timer,
}

/// `node.events()` with the one input (and, `busy`, three idle inputs and a timer).
fn events(node: &Node, samples: usize, busy: bool) -> anyhow::Result<Vec<f64>> {
    let mut events = node.events::<Ev>();
    events.input("tick", Ev::Tick)?;
    if busy {
        for name in IDLE {
            events.input(name, |_: Tick| Ev::Idle)?;
        }
        events.timer(TIMER_PERIOD, || Ev::Timer)?;
    }
    let mut latencies = Vec::with_capacity(samples);
    let mut seen = 0;
    while latencies.len() < samples {
        let event = events
            .next_timeout(PEER_TIMEOUT)
            .ok_or_else(|| anyhow::anyhow!("no message within {PEER_TIMEOUT:?}"))?;
        let tick = match event.value {
            Ev::Tick(tick) => tick,
            Ev::Idle | Ev::Timer => continue,
        };
        let now = now_ns();
        seen += 1;
        if seen > WARMUP {
            latencies.push(us(now, tick.header.stamp_ns));
        }
    }
    Ok(latencies)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jitter_stays_below_its_bound() {
        let mut jitter = Jitter(1);
        let values: Vec<u64> = (0..1000).map(|_| jitter.below(2000)).collect();
        assert!(values.iter().all(|v| *v < 2000));
        assert!(values.iter().any(|v| *v < 500) && values.iter().any(|v| *v > 1500));
    }
}
