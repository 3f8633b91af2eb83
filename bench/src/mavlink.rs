//! `hitl-bench mavlink`: the mavlink operator against the pymavlink mock autopilot
//! (tests/mavlink_peer_mock.py), which decodes every message the operator sends with pymavlink,
//! never with the crate that encoded it.
//!
//! The operator runs in this process, as operators/mavlink/tests/mock.rs runs it: in a flow only
//! the arbiter may command a vehicle (DF014), and here a driver plays the arbiter. The driver
//! and the probe are this executable again (`mavlink-driver`), so this process's CPU is the
//! operator's own. The driver takes off, then sends 20 velocity commands a second, each with a
//! velocity of its own, stamping when it publishes each; the mock prints every message at its
//! arrival with the wall clock, and numbers each `HIGHRES_IMU` it sends in the x gyro. So:
//! command → wire is the mock's arrival of the setpoint carrying a command's velocity − that
//! command's publication; wire → `imu` is the probe's arrival of a sample − the mock's send.

use std::{
    collections::{BTreeMap, HashMap},
    io::{BufRead, BufReader},
    path::{Path, PathBuf},
    process::{Child, Command, ExitCode, Stdio},
    sync::{mpsc, Arc, Mutex},
    time::{Duration, Instant},
};

use anyhow::Context;
use hitl_op_mavlink::Mavlink;
use hitl_schemas::{FlightMode, Imu, VehicleCommand, VehicleState, Velocity};
use hitl_sdk::{
    keys, now_ns,
    wiring::{InputWiring, OutputWiring, Wiring},
    InputMode, Node, Operator, Rate,
};
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use zenoh::Wait;

use crate::{
    cpu::{cpu_ticks, share},
    flows::Scratch,
    stats::{mark, us, Summary},
};

const FLOW: &str = "bench-mavlink";
const COMMAND_HZ: f64 = 20.0;
/// Commands' forward speeds: 0.3 m/s plus 10 µm/s per command, so that each setpoint names the
/// command it came from (MAVLink's f32 keeps them apart by far).
const VX_BASE: f64 = 0.3;
const VX_STEP: f64 = 1e-5;
/// The mock's x-gyro step per HIGHRES_IMU sample (`--imu-counter`).
const GYRO_STEP: f64 = 1e-6;
/// The budgets (issue's table): setpoints at 20 Hz with interval p99 ≤ 75 ms, command → wire
/// and wire → topic p99 ≤ 5 ms, ≤ 5 % of a core, nothing unparsed.
const BUDGET_INTERVAL_P99_MS: f64 = 75.0;
const BUDGET_LATENCY_P99_MS: f64 = 5.0;
const BUDGET_CPU: f64 = 0.05;

/// The mavlink operator against the pymavlink mock: setpoint rate and interval, command → wire,
/// wire → `imu`, the operator's CPU and what pymavlink could not parse.
///
/// Runs from the repository root (it starts tests/mavlink_peer_mock.py with the project's
/// .venv, which has pymavlink).
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Seconds of velocity commands at 20 Hz, after the takeoff.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// The Python with pymavlink (scripts/setup makes it).
    #[arg(long, default_value = ".venv/bin/python")]
    python: PathBuf,
    /// The autopilot the mock plays.
    #[arg(long, default_value = "ardupilot", value_parser = ["ardupilot", "px4"])]
    autopilot: String,
    /// Zenoh port of the operator's session.
    #[arg(long, default_value_t = 7469)]
    port: u16,
    /// UDP port the operator listens on for the mock.
    #[arg(long, default_value_t = 14561)]
    udp_port: u16,
    /// Keep the driver's report.
    #[arg(long)]
    keep: bool,
}

#[derive(Debug, clap::Args)]
pub struct DriverArgs {
    #[arg(long)]
    port: u16,
    #[arg(long)]
    seconds: f64,
    #[arg(long)]
    report: PathBuf,
}

/// What the driver and probe saw, for the parent to pair with the mock's lines.
#[derive(Debug, Default, Serialize, Deserialize)]
struct DriverReport {
    /// (key of the command's vx, wall ns when published), in order.
    sent: Vec<(i64, u64)>,
    /// (sample number from the x gyro, wall ns of arrival).
    imu: Vec<(i64, u64)>,
    /// The measured window, wall ns.
    window: (u64, u64),
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; numbers mean little. Build with `cargo build --release -p hitl-bench` and run `target/release/hitl-bench mavlink`.");
    }
    anyhow::ensure!(
        args.seconds >= 1.0 && args.seconds < 3600.0,
        "--seconds must be in [1, 3600)"
    );
    let repo = std::env::current_dir()?;
    let mock_py = repo.join("tests/mavlink_peer_mock.py");
    for file in [&mock_py, &args.python] {
        anyhow::ensure!(
            file.exists(),
            "{} not found: run hitl-bench mavlink from the repository root, after scripts/setup",
            file.display()
        );
    }
    let mut scratch = Scratch::new("mavlink")?;
    if args.keep {
        scratch.keep();
    }
    let report_path = scratch.path("driver.json");
    let mut mock = Mock::start(&repo.join(&args.python), &mock_py, &args)?;
    let _vehicle = start_vehicle(&args)?;
    let mut driver = Command::new(std::env::current_exe()?)
        .args(["mavlink-driver", "--port", &args.port.to_string()])
        .args(["--seconds", &args.seconds.to_string()])
        .arg("--report")
        .arg(&report_path)
        .stdout(Stdio::piped())
        .spawn()
        .context("cannot start the driver")?;
    let lines = driver.stdout.take().context("the driver's stdout")?;
    let mut lines = BufReader::new(lines).lines();
    let flying = lines.any(|line| line.is_ok_and(|l| l == "flying"));
    anyhow::ensure!(flying, "the driver never took off; see its lines above");
    let pids = [std::process::id(), mock.child.id()];
    let before = pids.map(cpu_ticks);
    let started = Instant::now();
    lines.for_each(drop);
    let status = driver.wait()?;
    let elapsed = started.elapsed();
    let after = pids.map(cpu_ticks);
    anyhow::ensure!(status.success(), "the driver failed ({status})");
    let report: DriverReport =
        serde_json::from_slice(&std::fs::read(&report_path)?).context("the driver's report")?;
    let seen = mock.lines();
    let cpu = [0, 1].map(|i| share(before[i], after[i], elapsed));
    print_table(&args, &report, &seen, cpu);
    Ok(ExitCode::SUCCESS)
}

/// The mock autopilot and its JSON lines, collected on a thread. Killed when dropped.
struct Mock {
    child: Child,
    rx: mpsc::Receiver<Value>,
}

impl Mock {
    fn start(python: &Path, script: &Path, args: &Args) -> anyhow::Result<Mock> {
        let mut child = Command::new(python)
            .arg(script)
            .args(["--url", &format!("udpout:127.0.0.1:{}", args.udp_port)])
            .args(["--autopilot", &args.autopilot, "--imu-counter"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .spawn()
            .context("cannot start the mock autopilot")?;
        let stdout = child.stdout.take().context("the mock's stdout")?;
        // Far above a run's lines (about 150 a second); a full one would stall the mock, not lose lines.
        let (tx, rx) = mpsc::sync_channel(1 << 20);
        std::thread::Builder::new()
            .name("mock-lines".into())
            .spawn(move || {
                for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                    if let Ok(value) = serde_json::from_str::<Value>(&line) {
                        if tx.send(value).is_err() {
                            return;
                        }
                    }
                }
            })?;
        Ok(Mock { child, rx })
    }

    fn lines(&mut self) -> Vec<Value> {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.rx.try_iter().collect()
    }
}

impl Drop for Mock {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn zenoh(port: u16, listen: bool) -> Value {
    let side = if listen { "listen" } else { "connect" };
    json!({ "mode": "peer", side: { "endpoints": [format!("tcp/127.0.0.1:{port}")] },
            "scouting": { "multicast": { "enabled": false } } })
}

/// The operator, on a thread of this process: `command` from the driver; `state` and `imu`.
fn start_vehicle(args: &Args) -> anyhow::Result<std::thread::JoinHandle<()>> {
    let output = |name: &str, r#type: &str| {
        (
            name.to_owned(),
            OutputWiring {
                key: keys::data(FLOW, "vehicle", name),
                r#type: Some(r#type.into()),
            },
        )
    };
    let wiring = Wiring {
        flow: FLOW.into(),
        operator: "vehicle".into(),
        inputs: BTreeMap::from([(
            "command".into(),
            InputWiring {
                key: keys::data(FLOW, "driver", "command"),
                r#type: Some("VehicleCommand".into()),
                mode: InputMode::Latest,
                queue: 1,
            },
        )]),
        outputs: BTreeMap::from([output("state", "VehicleState"), output("imu", "Imu")]),
        params: json!({
            "url": format!("udpin:127.0.0.1:{}", args.udp_port),
            "autopilot": args.autopilot,
            "allow_arm": true,
            "takeoff_alt_m": 1.5,
            "setpoint_hz": COMMAND_HZ,
            "imu_hz": 50.0,
        }),
        zenoh: zenoh(args.port, true),
    };
    let node = Node::from_wiring(wiring)?;
    let config = Mavlink::configure(node.params()?, Path::new("."))?;
    Ok(std::thread::Builder::new()
        .name("vehicle".into())
        .spawn(move || {
            if let Err(e) = Mavlink::run(node, config) {
                eprintln!("error: the mavlink operator: {e}");
            }
        })?)
}

/// `mavlink-driver`: takes off, prints `flying`, commands for `--seconds`, lands, writes the
/// report.
pub fn driver(args: DriverArgs) -> anyhow::Result<ExitCode> {
    let wiring = Wiring {
        flow: FLOW.into(),
        operator: "driver".into(),
        inputs: BTreeMap::new(),
        outputs: BTreeMap::from([(
            "command".to_owned(),
            OutputWiring {
                key: keys::data(FLOW, "driver", "command"),
                r#type: Some("VehicleCommand".into()),
            },
        )]),
        params: Value::Null,
        zenoh: zenoh(args.port, false),
    };
    let node = Node::from_wiring(wiring)?;
    let mut output = node.output::<VehicleCommand>("command")?;
    let session = node.session();
    let altitude = Arc::new(Mutex::new(0.0_f64));
    let seen = Arc::clone(&altitude);
    let _state = session
        .declare_subscriber(keys::data(FLOW, "vehicle", "state"))
        .callback(move |sample| {
            if let Ok(s) = hitl_schemas::decode::<VehicleState>(&sample.payload().to_bytes()) {
                if let Ok(mut a) = seen.lock() {
                    *a = s.altitude_m;
                }
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let imu = Arc::new(Mutex::new(Vec::<(i64, u64)>::new()));
    let arrivals = Arc::clone(&imu);
    let _imu = session
        .declare_subscriber(keys::data(FLOW, "vehicle", "imu"))
        .callback(move |sample| {
            let at = now_ns();
            if let Ok(i) = hitl_schemas::decode::<Imu>(&sample.payload().to_bytes()) {
                let n = (i.gyro_rad_s[0] / GYRO_STEP).round() as i64;
                if let Ok(mut v) = arrivals.lock() {
                    v.push((n, at));
                }
            }
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut rate = Rate::new(COMMAND_HZ).context("the command rate")?;
    let command = |mode, vx| VehicleCommand {
        mode,
        velocity: Velocity {
            vx_m_s: vx,
            ..Velocity::default()
        },
        ..VehicleCommand::default()
    };
    let deadline = Instant::now() + Duration::from_secs(60);
    while altitude.lock().map_or(0.0, |a| *a) < 1.35 {
        anyhow::ensure!(
            Instant::now() < deadline,
            "not at 1.35 m within 60 s of TakingOff"
        );
        output.send(command(FlightMode::TakingOff, 0.0))?;
        rate.sleep();
    }
    println!("flying");
    let mut report = DriverReport::default();
    let start = now_ns();
    let count = (args.seconds * COMMAND_HZ) as i64;
    for k in 0..count {
        let at = now_ns();
        output.send(command(FlightMode::Velocity, VX_BASE + VX_STEP * k as f64))?;
        report.sent.push((k, at));
        rate.sleep();
    }
    report.window = (start, now_ns());
    for _ in 0..(COMMAND_HZ as usize) {
        output.send(command(FlightMode::Landing, 0.0))?;
        rate.sleep();
    }
    report.imu = imu.lock().map(|v| v.clone()).unwrap_or_default();
    std::fs::write(&args.report, serde_json::to_vec(&report)?)?;
    Ok(ExitCode::SUCCESS)
}

/// The key of a setpoint's forward speed: which command it came from.
fn vx_key(vx: f64) -> i64 {
    ((vx - VX_BASE) / VX_STEP).round() as i64
}

fn print_table(args: &Args, report: &DriverReport, seen: &[Value], cpu: [Option<f64>; 2]) {
    let (from, to) = report.window;
    let wall = |v: &Value| v["wall_ns"].as_u64().unwrap_or(0);
    let in_window = |v: &Value| (from..=to).contains(&wall(v));
    let setpoints: Vec<&Value> = seen
        .iter()
        .filter(|v| v["rx"] == "SET_POSITION_TARGET_LOCAL_NED" && in_window(v))
        .collect();
    let intervals: Vec<f64> = setpoints
        .windows(2)
        .map(|w| us(wall(w[1]), wall(w[0])) / 1e3)
        .collect();
    let sent: HashMap<i64, u64> = report.sent.iter().copied().collect();
    let mut matched = std::collections::HashSet::new();
    let command_to_wire: Vec<f64> = setpoints
        .iter()
        .filter_map(|v| {
            let key = vx_key(v["vx"].as_f64()?);
            let at = *sent.get(&key)?;
            matched.insert(key).then(|| us(wall(v), at) / 1e3)
        })
        .collect();
    let imu_sent: HashMap<i64, u64> = seen
        .iter()
        .filter(|v| v["tx"] == "HIGHRES_IMU" && in_window(v))
        .filter_map(|v| Some((v["n"].as_i64()?, wall(v))))
        .collect();
    let wire_to_imu: Vec<f64> = report
        .imu
        .iter()
        .filter_map(|(n, at)| Some(us(*at, *imu_sent.get(n)?) / 1e3))
        .collect();
    let unparsed = seen.iter().filter(|v| v["rx"] == "BAD_DATA").count();
    let seconds = (to - from) as f64 / 1e9;
    let rate = setpoints.len() as f64 / seconds;
    let (interval, c2w, w2i) = (
        Summary::of(&intervals),
        Summary::of(&command_to_wire),
        Summary::of(&wire_to_imu),
    );
    let cpu_text = |c: Option<f64>| c.map_or("—".into(), |c| format!("{:.1} %", 100.0 * c));
    println!("| what | count | rate | p50 (ms) | p99 (ms) | max (ms) |\n|---|---|---|---|---|---|");
    println!(
        "| setpoint interval at the mock (`SET_POSITION_TARGET_LOCAL_NED`) | {} | {rate:.2} Hz | {:.2} | {:.2} | {:.2} |",
        setpoints.len(),
        interval.p50,
        interval.p99,
        interval.max
    );
    println!(
        "| command published → its setpoint at the mock | {} of {} | — | {:.2} | {:.2} | {:.2} |",
        c2w.count,
        report.sent.len(),
        c2w.p50,
        c2w.p99,
        c2w.max
    );
    println!(
        "| `HIGHRES_IMU` sent → `vehicle/imu` at the probe | {} of {} | — | {:.2} | {:.2} | {:.2} |",
        w2i.count,
        imu_sent.len(),
        w2i.p50,
        w2i.p99,
        w2i.max
    );
    println!();
    println!(
        "{seconds:.0} s of velocity commands at 20 Hz, the mock as {}. CPU: the operator {} \
         (this process: the operator alone, with its Zenoh session), the mock {}. Budgets: \
         20 Hz with interval p99 ≤ {BUDGET_INTERVAL_P99_MS} ms: {rate:.2} Hz, {:.2} ms {}; \
         command → wire p99 ≤ {BUDGET_LATENCY_P99_MS} ms: {:.2} ms {}; wire → `imu` p99 ≤ \
         {BUDGET_LATENCY_P99_MS} ms: {:.2} ms {}; CPU ≤ {:.0} %: {}; unparsed by pymavlink: \
         {unparsed} {}.",
        args.autopilot,
        cpu_text(cpu[0]),
        cpu_text(cpu[1]),
        interval.p99,
        mark((rate - COMMAND_HZ).abs() < 0.5 && interval.p99 <= BUDGET_INTERVAL_P99_MS),
        c2w.p99,
        mark(c2w.p99 <= BUDGET_LATENCY_P99_MS),
        w2i.p99,
        mark(w2i.p99 <= BUDGET_LATENCY_P99_MS),
        100.0 * BUDGET_CPU,
        mark(cpu[0].is_some_and(|c| c <= BUDGET_CPU)),
        mark(unparsed == 0),
    );
}
