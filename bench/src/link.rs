//! `hitl-bench link`: one-way command latency from the ground station to the vehicle
//! across two network namespaces joined by a veth pair (netns.rs), the SDK against raw Zenoh,
//! on plain TCP and on the secured link (QUIC with mutual TLS, and the flow's access control),
//! in one run.
//!
//! Each measurement is two processes (link_peer.rs): the sender in the ground station's
//! namespace, the receiver in the vehicle's; the receiver listens on its veth address, the
//! sender connects to it — the direct operator-to-operator link a flow that spans machines
//! makes. Both namespaces read the one machine's CLOCK_REALTIME, so arrival − send time is the
//! one-way latency. Sessions are configured as a flow's operators are (`zenoh_config::peer`,
//! `across_machines`), and the secured ones with `hitl_launch::security` from certificates
//! that `hitl-flow certs` makes. Rounds run every case once each, in rotating order, so the
//! drift of a shared machine falls on all of them alike; samples are pooled over the rounds.

use std::{
    collections::BTreeMap,
    fs::File,
    io::{BufRead, BufReader},
    path::{Path, PathBuf},
    process::{Child, Command, ExitCode, Stdio},
    sync::mpsc,
    time::Duration,
};

use anyhow::Context;
use hitl_launch::{
    agent::config::across_machines,
    security::{self, FlowAccess, Identity, Secured},
};
use hitl_sdk::zenoh_config;
use serde_json::{json, Value};

use crate::{
    flows::Scratch,
    hop::Api,
    link_peer::{self, Arrivals, FLOW, RECEIVER, SENDER},
    netns::{Host, Net},
    stats::{mark, Summary},
};

/// The ratio SDK/raw the issue asks for (docs/benchmarks.md).
const GOAL: f64 = 1.2;
/// Certificate names: the ground station (the flow's owner) and the drone's agent.
const GCS: &str = "gcs";
const EDGE: &str = "edge";

/// Command latency ground station → vehicle across two network namespaces: the SDK against
/// raw Zenoh, plain TCP against the secured link (QUIC with mutual TLS, access control).
///
/// Makes two network namespaces joined by a veth pair (root and iproute2 needed; removed again
/// at the end, on an error and on Ctrl-C), a lab CA and certificates for both ends, and sends
/// commands the size of an encoded VehicleCommand from one namespace to the other at each
/// --rates, with raw Zenoh and with the SDK (the arbiter's output to the vehicle driver's
/// input), on each link. Prints p50/p99 per case, the ratios SDK/raw (goal ≤ 1.2) and
/// secured/plain, as Markdown.
///
/// Build with `--release` first.
#[derive(Debug, clap::Args)]
#[command(after_help = "Example:\n  \
    cargo build --release -p hitl-flow -p hitl-bench\n  \
    sudo target/release/hitl-bench link                 # ~4 minutes\n  \
    sudo target/release/hitl-bench link --samples 300 --rounds 1 --rates 50   # a quick look")]
pub struct Args {
    /// Latency samples per rate, link and API, split over the rounds.
    #[arg(long, default_value_t = 1500)]
    samples: usize,
    /// Command rates in Hz: the arbiter's 50 Hz control rate and a faster one.
    #[arg(long, value_delimiter = ',', default_value = "50,500")]
    rates: Vec<f64>,
    /// Rounds; each measures every link and API once, in rotating order.
    #[arg(long, default_value_t = 3)]
    rounds: usize,
    /// First port inside the namespaces; each measurement takes the next one.
    #[arg(long, default_value_t = 7480)]
    port: u16,
    /// Keep the certificates, session configurations and peers' logs.
    #[arg(long)]
    keep: bool,
}

/// The link between the two hosts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Link {
    Tcp,
    Mtls,
    /// A secured flow's link: mutual TLS and the flow's access rules.
    MtlsAcl,
}

impl Link {
    const ALL: [Link; 3] = [Link::Tcp, Link::Mtls, Link::MtlsAcl];

    fn label(self) -> &'static str {
        match self {
            Link::Tcp => "TCP",
            Link::Mtls => "QUIC + mTLS",
            Link::MtlsAcl => "QUIC + mTLS + ACL",
        }
    }
}

fn api_name(api: Api) -> &'static str {
    match api {
        Api::Raw => "raw",
        Api::Sdk => "sdk",
    }
}

/// The two machines' certificates and the flow's access rules.
struct Lab {
    gcs: Identity,
    edge: Identity,
    access_control: Value,
}

/// One rate's samples per case, pooled over the rounds, and each round's summary.
#[derive(Default)]
struct Results {
    pooled: BTreeMap<(Link, bool), Vec<f64>>,
    rounds: BTreeMap<(Link, bool), Vec<Summary>>,
}

impl Results {
    fn add(&mut self, link: Link, api: Api, latencies: Vec<f64>) {
        let case = (link, api == Api::Sdk);
        self.rounds
            .entry(case)
            .or_default()
            .push(Summary::of(&latencies));
        self.pooled.entry(case).or_default().extend(latencies);
    }

    fn summary(&self, link: Link, api: Api) -> Summary {
        let samples = self.pooled.get(&(link, api == Api::Sdk));
        Summary::of(samples.map_or(&[][..], Vec::as_slice))
    }

    /// Each round's p50 ratio SDK/raw on `link`.
    fn round_ratios(&self, link: Link) -> Vec<f64> {
        let of = |sdk| self.rounds.get(&(link, sdk)).cloned().unwrap_or_default();
        of(false)
            .iter()
            .zip(of(true).iter())
            .map(|(raw, sdk)| sdk.p50 / raw.p50)
            .collect()
    }
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-flow -p hitl-bench`.");
    }
    anyhow::ensure!(
        args.rounds > 0 && args.samples >= args.rounds,
        "--rounds must be positive and --samples at least --rounds"
    );
    anyhow::ensure!(
        !args.rates.is_empty() && args.rates.iter().all(|r| (1.0..=5000.0).contains(r)),
        "--rates must be between 1 and 5000 Hz"
    );
    let mut scratch = Scratch::new("link")?;
    if args.keep {
        scratch.keep();
    }
    // Both found before the namespaces exist: a missing hitl-flow is said at once.
    let exe = crate::exe::bench()?;
    let hitl_flow = crate::exe::hitl_flow()?;
    let (dir, keep) = (scratch.dir.clone(), args.keep);
    let net = Net::new(move || {
        if !keep {
            let _ = std::fs::remove_dir_all(&dir);
        }
    })?;
    let lab = make_lab(&hitl_flow, &scratch.dir)?;
    let size = link_peer::command_size()?;
    eprintln!(
        "{} → {} over a veth pair; commands of {size} bytes; {} samples per case and rate in {} rounds",
        net.gcs.ns, net.edge.ns, args.samples, args.rounds
    );
    let cases: Vec<(Link, Api)> = Link::ALL
        .iter()
        .flat_map(|&link| [(link, Api::Raw), (link, Api::Sdk)])
        .collect();
    let per_round = args.samples.div_ceil(args.rounds);
    let mut results: Vec<Results> = args.rates.iter().map(|_| Results::default()).collect();
    let mut port = args.port;
    let measured = (|| {
        for round in 0..args.rounds {
            for (rate, result) in args.rates.iter().zip(results.iter_mut()) {
                for offset in 0..cases.len() {
                    let (link, api) = cases[(round + offset) % cases.len()];
                    port = port.checked_add(1).context("--port: ran out of ports")?;
                    let run = Measurement {
                        exe: &exe,
                        net: &net,
                        lab: &lab,
                        dir: &scratch.dir,
                        link,
                        api,
                        rate: *rate,
                        samples: per_round,
                        port,
                    };
                    let latencies = run.run()?;
                    let s = Summary::of(&latencies);
                    eprintln!(
                        "round {}/{} · {rate} Hz · {} · {}: p50 {:.0} µs, p99 {:.0} µs ({} samples)",
                        round + 1,
                        args.rounds,
                        link.label(),
                        api_name(api),
                        s.p50,
                        s.p99,
                        s.count
                    );
                    result.add(link, api, latencies);
                }
            }
        }
        anyhow::Ok(())
    })();
    if let Err(e) = measured {
        scratch.keep();
        return Err(e);
    }
    print_tables(&args, size, &results);
    Ok(ExitCode::SUCCESS)
}

/// A lab CA and certificates for both ends, made by `hitl-flow certs` as a user would.
fn make_lab(hitl_flow: &Path, dir: &Path) -> anyhow::Result<Lab> {
    let certs = dir.join("certs");
    let certs_arg = certs.display().to_string();
    for args in [
        vec!["certs", "init", "--dir", &certs_arg],
        vec!["certs", "issue", GCS, EDGE, "--dir", &certs_arg],
    ] {
        let out = Command::new(hitl_flow)
            .args(&args)
            .output()
            .context("cannot run `hitl-flow certs`")?;
        anyhow::ensure!(
            out.status.success(),
            "`hitl-flow {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let access = FlowAccess {
        flow: FLOW.into(),
        owner: GCS.into(),
        local: vec![SENDER.into()],
        agents: vec![(EDGE.into(), vec![RECEIVER.into()])],
    };
    Ok(Lab {
        gcs: Identity::load(&certs.join(GCS))?,
        edge: Identity::load(&certs.join(EDGE))?,
        access_control: security::flow_rules(&access),
    })
}

/// One measurement: a receiver in the vehicle's namespace, a sender in the ground station's.
struct Measurement<'a> {
    exe: &'a Path,
    net: &'a Net,
    lab: &'a Lab,
    dir: &'a Path,
    link: Link,
    api: Api,
    rate: f64,
    samples: usize,
    port: u16,
}

impl Measurement<'_> {
    /// The sender's and the receiver's session configurations, as a flow's operators get them.
    fn configs(&self) -> anyhow::Result<(Value, Value)> {
        let listen = format!("tcp/{}:{}", self.net.edge.addr, self.port);
        let session = || {
            let mut config = zenoh_config::peer(0);
            across_machines(&mut config);
            config
        };
        let mut sender = session();
        sender["connect"] = json!({ "endpoints": [listen] });
        let mut receiver = session();
        receiver["listen"] = json!({ "endpoints": [listen] });
        receiver["connect"] = json!({ "endpoints": [] });
        for (config, identity) in [
            (&mut sender, &self.lab.gcs),
            (&mut receiver, &self.lab.edge),
        ] {
            match self.link {
                Link::Tcp => {}
                Link::Mtls => security::secure(config, identity)?,
                Link::MtlsAcl => Secured {
                    identity: identity.clone(),
                    access_control: self.lab.access_control.clone(),
                }
                .apply(config)?,
            }
        }
        Ok((sender, receiver))
    }

    fn run(&self) -> anyhow::Result<Vec<f64>> {
        let (sender, receiver) = self.configs()?;
        let warmup = ((self.rate / 2.0) as usize).max(25);
        let mut receiver = self.start(&self.net.edge, "receive", &receiver, |c| {
            c.args(["--samples", &self.samples.to_string()])
                .args(["--warmup", &warmup.to_string()])
                .stdout(Stdio::piped());
        })?;
        let lines = receiver.lines()?;
        let first = receiver.expect_line(&lines, Duration::from_secs(30), "subscription")?;
        anyhow::ensure!(
            first == "ready",
            "the receiver printed {first:?} instead of `ready`"
        );
        let _sender = self.start(&self.net.gcs, "send", &sender, |c| {
            c.args(["--rate-hz", &self.rate.to_string()])
                .stdout(Stdio::null());
        })?;
        let seconds = (self.samples + warmup) as f64 / self.rate + 60.0;
        let timeout = Duration::try_from_secs_f64(seconds).unwrap_or(Duration::from_secs(3600));
        let report = receiver.expect_line(&lines, timeout, "report")?;
        let arrivals: Arrivals = serde_json::from_str(&report)
            .with_context(|| format!("bad report from the receiver: {report}"))?;
        Ok(arrivals.latencies_us)
    }

    /// Starts `hitl-bench link-peer` as `role` in `host`'s namespace, its stderr to a log file.
    fn start(
        &self,
        host: &Host,
        role: &str,
        config: &Value,
        more: impl FnOnce(&mut Command),
    ) -> anyhow::Result<Peer> {
        let name = format!("{}-{}-{role}", self.port, api_name(self.api));
        let config_path = self.dir.join(format!("{name}.json"));
        std::fs::write(&config_path, serde_json::to_vec_pretty(config)?)
            .with_context(|| format!("cannot write {}", config_path.display()))?;
        let log = self.dir.join(format!("{name}.log"));
        let mut command = host.command(self.exe);
        command
            .args(["link-peer", "--role", role])
            .args(["--api", api_name(self.api)])
            .arg("--config")
            .arg(&config_path)
            .env("NO_COLOR", "1")
            .stderr(File::create(&log).with_context(|| format!("cannot write {}", log.display()))?);
        more(&mut command);
        let child = command
            .spawn()
            .with_context(|| format!("cannot start the {role} peer in {}", host.ns))?;
        Ok(Peer {
            child,
            log,
            what: format!(
                "{} {} {}",
                self.link.label(),
                api_name(self.api),
                if role == "send" { "sender" } else { "receiver" }
            ),
        })
    }
}

/// A peer process, killed when dropped.
struct Peer {
    child: Child,
    log: PathBuf,
    what: String,
}

impl Peer {
    /// Its stdout, line by line, from a reader thread.
    fn lines(&mut self) -> anyhow::Result<mpsc::Receiver<String>> {
        let stdout = self.child.stdout.take().context("the peer has no stdout")?;
        let (tx, rx) = mpsc::sync_channel(4);
        std::thread::Builder::new()
            .name("link-peer-out".into())
            .spawn(move || {
                for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            })
            .context("cannot start a reader thread")?;
        Ok(rx)
    }

    /// The next line, within `timeout`; else the error with the end of the peer's log.
    fn expect_line(
        &mut self,
        lines: &mpsc::Receiver<String>,
        timeout: Duration,
        what: &str,
    ) -> anyhow::Result<String> {
        match lines.recv_timeout(timeout) {
            Ok(line) => Ok(line),
            Err(e) => {
                let status = match self.child.try_wait() {
                    Ok(Some(status)) => format!("exited ({status})"),
                    _ if e == mpsc::RecvTimeoutError::Timeout => {
                        format!("no {what} within {timeout:?}")
                    }
                    _ => "closed its output".into(),
                };
                let log = std::fs::read_to_string(&self.log).unwrap_or_default();
                let tail: Vec<&str> = log.lines().rev().take(15).collect();
                let tail: Vec<&str> = tail.into_iter().rev().collect();
                anyhow::bail!(
                    "the {} {status}; {} ends:\n{}",
                    self.what,
                    self.log.display(),
                    tail.join("\n")
                )
            }
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn print_tables(args: &Args, size: usize, results: &[Results]) {
    let ratio = |a: f64, b: f64| a / b;
    let goal = |r: f64| format!("{r:.2} {}", mark(r <= GOAL));
    println!("| rate | link | raw p50 (µs) | SDK p50 (µs) | SDK/raw p50 | raw p99 (µs) | SDK p99 (µs) | SDK/raw p99 | SDK/raw p50 per round |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (rate, result) in args.rates.iter().zip(results) {
        for link in Link::ALL {
            let (raw, sdk) = (
                result.summary(link, Api::Raw),
                result.summary(link, Api::Sdk),
            );
            let rounds: Vec<String> = result
                .round_ratios(link)
                .iter()
                .map(|r| format!("{r:.2}"))
                .collect();
            println!(
                "| {rate} Hz | {} | {:.0} | {:.0} | {} | {:.0} | {:.0} | {} | {} |",
                link.label(),
                raw.p50,
                sdk.p50,
                goal(ratio(sdk.p50, raw.p50)),
                raw.p99,
                sdk.p99,
                goal(ratio(sdk.p99, raw.p99)),
                rounds.join(", ")
            );
        }
    }
    println!();
    println!("| rate | ratio | p50 | p99 |");
    println!("|---|---|---|---|");
    for (rate, result) in args.rates.iter().zip(results) {
        let s = |link, api| result.summary(link, api);
        for (what, secured, plain) in [
            (
                "raw: QUIC + mTLS / TCP",
                s(Link::Mtls, Api::Raw),
                s(Link::Tcp, Api::Raw),
            ),
            (
                "raw: QUIC + mTLS + ACL / TCP",
                s(Link::MtlsAcl, Api::Raw),
                s(Link::Tcp, Api::Raw),
            ),
            (
                "SDK: QUIC + mTLS + ACL / TCP",
                s(Link::MtlsAcl, Api::Sdk),
                s(Link::Tcp, Api::Sdk),
            ),
            (
                "secured SDK / raw QUIC + mTLS",
                s(Link::MtlsAcl, Api::Sdk),
                s(Link::Mtls, Api::Raw),
            ),
        ] {
            println!(
                "| {rate} Hz | {what} | {:.2} | {:.2} |",
                ratio(secured.p50, plain.p50),
                ratio(secured.p99, plain.p99)
            );
        }
    }
    println!();
    println!(
        "One-way latency, ground station namespace → vehicle namespace over a veth pair; \
         {size}-byte commands; {} samples per case and rate in {} rounds. Goal: SDK/raw ≤ {GOAL}.",
        args.samples, args.rounds
    );
}
