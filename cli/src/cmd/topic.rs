mod declared;
mod list;
mod publish;

use std::{
    process::ExitCode,
    time::{Duration, Instant},
};

use zenoh::{sample::Sample, Wait};

/// The keys of a running flow: what its operators declare, the messages on them, a message of
/// your own. Keys are `flow/operator/output`; echo and hz take any key expression
/// (`hitl/flow/**`).
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Every key the running flow's operators publish or subscribe to: its type, rate,
    /// publishers and subscribers (asked of the operators themselves, so also for a flow on
    /// another machine or started with --set).
    List {
        flow: String,
        /// Seconds to count messages for the rates (0: no rates).
        #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
        window: f64,
        #[arg(long, value_enum, default_value_t)]
        format: list::Format,
        #[command(flatten)]
        port: super::RemoteArg,
    },
    /// One key: its type, rate, publishers and subscribers.
    Info {
        key: String,
        /// Seconds to count messages for the rate (0: no rate).
        #[arg(long, value_name = "SECONDS", default_value_t = 1.0)]
        window: f64,
        #[arg(long, value_enum, default_value_t)]
        format: list::Format,
        #[command(flatten)]
        port: super::RemoteArg,
    },
    /// Publish a message written as JSON, encoded into the key's type (as the flow declares it,
    /// or --type); the header (seq, stamp, stream) is filled in where the JSON leaves it out.
    /// A vehicle's command key, or any other only an arbiter feeds, is refused.
    #[command(after_help = "Examples:\n  \
        hitl-flow topic pub example/tool/tick '{\"count\": 7}' --type Tick --count 1\n  \
        hitl-flow topic pub my-flow/tool/pose '{\"position\": [0, 0, 1], \"orientation\": [1, 0, 0, 0]}' --type Pose --rate 10")]
    Pub {
        key: String,
        /// The message, as `topic echo` prints one (`hitl-flow schema TYPE` lists the fields).
        json: String,
        /// The message type, when no operator of the flow declares the key.
        #[arg(long, value_name = "TYPE")]
        r#type: Option<String>,
        /// Messages per second.
        #[arg(long, value_name = "HZ", default_value_t = 1.0)]
        rate: f64,
        /// Exit after this many messages (default: until Ctrl-C).
        #[arg(long, value_name = "N")]
        count: Option<u64>,
        /// Publish even a vehicle command or an episode event (a bench with no vehicle).
        #[arg(long)]
        allow_command: bool,
        #[command(flatten)]
        port: super::RemoteArg,
    },
    /// Print each message as one line of JSON, decoded by its type.
    Echo {
        key: String,
        /// Exit after this many messages.
        #[arg(long)]
        count: Option<u64>,
        /// Print byte fields (image pixels) in full instead of as "<N bytes>".
        #[arg(long)]
        full: bool,
        #[command(flatten)]
        port: super::RemoteArg,
    },
    /// Print the message rate once a second.
    Hz {
        key: String,
        /// Exit after this many reports.
        #[arg(long)]
        count: Option<u64>,
        #[command(flatten)]
        port: super::RemoteArg,
    },
}

pub fn run(command: Command) -> anyhow::Result<ExitCode> {
    match command {
        Command::List {
            flow,
            window,
            format,
            port,
        } => list::list(
            &super::remote_session(&port)?,
            &flow,
            seconds(window)?,
            format,
        ),
        Command::Info {
            key,
            window,
            format,
            port,
        } => list::info(
            &super::remote_session(&port)?,
            &super::full_key(&key),
            seconds(window)?,
            format,
        ),
        Command::Pub {
            key,
            json,
            r#type,
            rate,
            count,
            allow_command,
            port,
        } => publish::publish(
            &super::remote_session(&port)?,
            publish::Request {
                key: &super::full_key(&key),
                json: &json,
                declared_type: r#type.as_deref(),
                rate_hz: rate,
                count,
                allow_command,
            },
        ),
        Command::Echo {
            key,
            count,
            full,
            port,
        } => echo(&super::full_key(&key), count, full, port),
        Command::Hz { key, count, port } => hz(&super::full_key(&key), count, port),
    }
}

fn seconds(window: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(window)
        .ok()
        .filter(|d| *d <= Duration::from_secs(60))
        .ok_or_else(|| anyhow::anyhow!("--window {window}: must be seconds in [0, 60]"))
}

/// The message as JSON: `{"key": ..., "type": ..., "message": {...}}`.
fn to_json(sample: &Sample, full: bool) -> serde_json::Value {
    let bytes = sample.payload().to_bytes();
    let type_name = sample
        .encoding()
        .to_string()
        .split_once(';')
        .map(|(_, schema)| schema.to_owned());
    let entry = type_name
        .as_deref()
        .and_then(hitl_schemas::registry::lookup);
    let message = match entry.map(|e| e.decode_json(&bytes)) {
        Some(Ok(json)) if full => json,
        Some(Ok(mut json)) => {
            elide_byte_arrays(&mut json);
            json
        }
        Some(Err(error)) => serde_json::json!({ "error": error.to_string() }),
        None => {
            serde_json::json!({ "bytes": bytes.len(), "encoding": sample.encoding().to_string() })
        }
    };
    serde_json::json!({ "key": sample.key_expr().as_str(), "type": type_name, "message": message })
}

/// Byte arrays longer than this print as `"<N bytes>"`: a camera frame is 300k numbers.
const ELIDE_BYTES_OVER: usize = 32;

fn elide_byte_arrays(value: &mut serde_json::Value) {
    match value {
        serde_json::Value::Array(items)
            if items.len() > ELIDE_BYTES_OVER
                && items.iter().all(|v| v.as_u64().is_some_and(|n| n <= 255)) =>
        {
            *value = serde_json::Value::String(format!("<{} bytes>", items.len()));
        }
        serde_json::Value::Array(items) => items.iter_mut().for_each(elide_byte_arrays),
        serde_json::Value::Object(fields) => fields.values_mut().for_each(elide_byte_arrays),
        _ => {}
    }
}

fn echo(
    key: &str,
    count: Option<u64>,
    full: bool,
    port: super::RemoteArg,
) -> anyhow::Result<ExitCode> {
    let session = super::remote_session(&port)?;
    let subscriber = session
        .declare_subscriber(key)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut seen = 0;
    while count.is_none_or(|c| seen < c) {
        let Ok(sample) = subscriber.recv() else { break };
        println!("{}", to_json(&sample, full));
        seen += 1;
    }
    Ok(ExitCode::SUCCESS)
}

fn hz(key: &str, count: Option<u64>, port: super::RemoteArg) -> anyhow::Result<ExitCode> {
    let session = super::remote_session(&port)?;
    let subscriber = session
        .declare_subscriber(key)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut reports = 0;
    let mut window_start = Instant::now();
    let mut arrivals: Vec<Instant> = Vec::new();
    while count.is_none_or(|c| reports < c) {
        let deadline = window_start + Duration::from_secs(1);
        if let Ok(Some(_)) = subscriber.recv_deadline(deadline) {
            arrivals.push(Instant::now());
            if Instant::now() < deadline {
                continue;
            }
        }
        let elapsed = window_start.elapsed().as_secs_f64();
        let periods: Vec<f64> = arrivals
            .windows(2)
            .map(|w| (w[1] - w[0]).as_secs_f64() * 1e3)
            .collect();
        let (min, max) = periods
            .iter()
            .fold((f64::MAX, 0.0f64), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        if periods.is_empty() {
            println!("{key}: {:.1} Hz", arrivals.len() as f64 / elapsed);
        } else {
            println!(
                "{key}: {:.1} Hz (period min {min:.2} ms, max {max:.2} ms)",
                arrivals.len() as f64 / elapsed
            );
        }
        arrivals.clear();
        window_start = Instant::now();
        reports += 1;
    }
    Ok(ExitCode::SUCCESS)
}
