//! `topic pub KEY JSON`: a message written by hand, encoded into the key's registry type and
//! published as an operator's output would be. Keys only an arbiter may feed are refused.

use std::{
    process::ExitCode,
    time::{Duration, Instant},
};

use hitl_schemas::Message;
use zenoh::{bytes::Encoding, Session, Wait};

/// How long `pub` waits for a first subscriber before it says so and publishes anyway.
const MATCH_WAIT: Duration = Duration::from_secs(5);

/// Types only an arbiter may put on a key (DF014's rule, docs/errors/DF014.md): a command reaches
/// a vehicle, an episode event starts, ends or resets one.
const ARBITER_ONLY: [&str; 2] = [
    hitl_schemas::VehicleCommand::TYPE_NAME,
    hitl_schemas::EpisodeEvent::TYPE_NAME,
];

pub struct Request<'a> {
    pub key: &'a str,
    pub json: &'a str,
    pub declared_type: Option<&'a str>,
    pub rate_hz: f64,
    pub count: Option<u64>,
    pub allow_command: bool,
}

pub fn publish(session: &Session, request: Request<'_>) -> anyhow::Result<ExitCode> {
    let shown = request.key.strip_prefix("hitl/").unwrap_or(request.key);
    let Some((flow, _, _)) = hitl_sdk::keys::parse_data(request.key) else {
        anyhow::bail!("{shown}: not a key of a flow's output; write FLOW/OPERATOR/OUTPUT");
    };
    anyhow::ensure!(
        request.rate_hz.is_finite() && request.rate_hz > 0.0 && request.rate_hz <= 1000.0,
        "--rate {}: must be in (0, 1000] Hz",
        request.rate_hz
    );
    let type_name = type_of(session, flow, shown, request.declared_type)?;
    if ARBITER_ONLY.contains(&type_name.as_str()) && !request.allow_command {
        anyhow::bail!(
            "{shown} carries {type_name}, which only an arbiter may publish: a command reaches the \
             vehicle past the deadman and the e-stop, an episode event resets it (DF014's rule, \
             docs/errors/DF014.md). Use `hitl-flow estop` to stop a vehicle; --allow-command \
             publishes anyway, on a bench with no vehicle"
        );
    }
    let entry = hitl_schemas::registry::lookup(&type_name).ok_or_else(|| {
        anyhow::anyhow!("{type_name} is no message type (`hitl-flow schema --list`)")
    })?;
    let mut message: serde_json::Value = serde_json::from_str(request.json)
        .map_err(|e| anyhow::anyhow!("the message is not JSON: {e}"))?;
    anyhow::ensure!(
        message.is_object(),
        "the message must be a JSON object of {type_name}'s fields (`hitl-flow schema {type_name}`)"
    );
    let publisher = session
        .declare_publisher(request.key.to_owned())
        .encoding(Encoding::APPLICATION_CBOR.with_schema(type_name.clone()))
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot publish on {shown}: {e}"))?;
    wait_for_a_subscriber(&publisher, shown);
    // As an SDK output: a stream of its own, so a receiver's freshness check takes it as new.
    let stream = hitl_sdk::new_stream_id();
    // The rate was checked to be in (0, 1000]: the period is finite and positive.
    let period =
        Duration::try_from_secs_f64(1.0 / request.rate_hz).unwrap_or(Duration::from_secs(1));
    let mut next = Instant::now();
    let mut seq = 0u64;
    while request.count.is_none_or(|count| seq < count) {
        fill_header(&mut message, seq, stream);
        let payload = entry.encode_json(message.clone()).map_err(|e| {
            anyhow::anyhow!("{e} (the fields are in `hitl-flow schema {type_name}`)")
        })?;
        publisher
            .put(payload)
            .wait()
            .map_err(|e| anyhow::anyhow!("cannot publish on {shown}: {e}"))?;
        println!("published {type_name} #{seq} on {shown}");
        seq += 1;
        next += period;
        if request.count.is_none_or(|count| seq < count) {
            std::thread::sleep(next.saturating_duration_since(Instant::now()));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The key's type: as `--type` says, as the flow's operators declare it, and never two.
fn type_of(
    session: &Session,
    flow: &str,
    shown: &str,
    declared_type: Option<&str>,
) -> anyhow::Result<String> {
    let ports = super::declared::ports(session, flow)?;
    let topics = super::declared::topics(&ports);
    let known = topics
        .iter()
        .find(|t| t.key == shown)
        .and_then(|t| t.r#type.clone());
    match (declared_type, known) {
        (Some(given), Some(known)) if given != known => {
            anyhow::bail!("--type {given}: the flow declares {shown} as {known}")
        }
        (Some(given), _) => Ok(given.to_owned()),
        (None, Some(known)) => Ok(known),
        (None, None) => anyhow::bail!(
            "no operator of flow '{flow}' declares {shown}, so its type is unknown: give it with \
             --type TYPE (`hitl-flow schema --list`)"
        ),
    }
}

/// A subscriber may still be connecting: wait for one (an event, not a pause), then publish
/// whether or not one came, saying so.
fn wait_for_a_subscriber(publisher: &zenoh::pubsub::Publisher<'_>, shown: &str) {
    let Ok(listener) = publisher.matching_listener().wait() else {
        return;
    };
    if publisher
        .matching_status()
        .wait()
        .is_ok_and(|status| status.matching())
    {
        return;
    }
    let deadline = Instant::now() + MATCH_WAIT;
    while let Ok(Some(status)) = listener.recv_deadline(deadline) {
        if status.matching() {
            return;
        }
    }
    eprintln!("no subscriber on {shown} after {MATCH_WAIT:?}: publishing anyway");
}

/// The header an SDK output would give: this run's stream, the next seq, the time now — each
/// only where the message does not set it itself.
fn fill_header(message: &mut serde_json::Value, seq: u64, stream: u64) {
    let Some(fields) = message.as_object_mut() else {
        return;
    };
    let header = fields
        .entry("header")
        .or_insert_with(|| serde_json::json!({}));
    if let Some(header) = header.as_object_mut() {
        header.insert("seq".into(), seq.into());
        header
            .entry("stamp_ns")
            .or_insert_with(|| hitl_sdk::now_ns().into());
        header.entry("stream").or_insert_with(|| stream.into());
    }
}
