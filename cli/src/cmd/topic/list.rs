//! `topic list FLOW` and `topic info KEY`: what the running flow declares, with the rates
//! measured over a short window.

use std::{
    collections::BTreeMap,
    process::ExitCode,
    time::{Duration, Instant},
};

use zenoh::{Session, Wait};

use super::declared::{self, Topic};

/// How `list` and `info` print.
#[derive(Debug, Clone, Copy, Default, clap::ValueEnum)]
pub enum Format {
    /// A table for people.
    #[default]
    Text,
    /// One JSON array (list) or object (info), for scripts.
    Json,
}

pub fn list(
    session: &Session,
    flow: &str,
    window: Duration,
    format: Format,
) -> anyhow::Result<ExitCode> {
    let mut topics = declared_topics(session, flow)?;
    measure_rates(session, flow, window, &mut topics)?;
    match format {
        Format::Json => println!("{}", serde_json::to_string_pretty(&topics)?),
        Format::Text => print_table(&topics),
    }
    Ok(ExitCode::SUCCESS)
}

pub fn info(
    session: &Session,
    key: &str,
    window: Duration,
    format: Format,
) -> anyhow::Result<ExitCode> {
    let shown = key.strip_prefix("hitl/").unwrap_or(key);
    let Some((flow, _, _)) = hitl_sdk::keys::parse_data(key) else {
        anyhow::bail!("{shown}: not a key of a flow's output; write FLOW/OPERATOR/OUTPUT");
    };
    let mut topics = declared_topics(session, flow)?;
    measure_rates(session, flow, window, &mut topics)?;
    let Some(topic) = topics.iter().find(|t| t.key == shown) else {
        let keys: Vec<&str> = topics.iter().map(|t| t.key.as_str()).collect();
        anyhow::bail!(
            "no operator of flow '{flow}' publishes or subscribes to {shown} (its keys: {})",
            keys.join(", ")
        );
    };
    match format {
        Format::Json => println!("{}", serde_json::to_string_pretty(topic)?),
        Format::Text => {
            println!("key:         {}", topic.key);
            println!(
                "type:        {}",
                topic.r#type.as_deref().unwrap_or("(undeclared)")
            );
            println!("rate:        {}", rate_text(topic.rate_hz));
            println!("publishers:  {}", list_text(&topic.publishers));
            println!("subscribers: {}", list_text(&topic.subscribers));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The flow's keys, or an error saying no operator of it answered.
pub fn declared_topics(session: &Session, flow: &str) -> anyhow::Result<Vec<Topic>> {
    let ports = declared::ports(session, flow)?;
    anyhow::ensure!(
        !ports.is_empty(),
        "no operator of flow '{flow}' answered: is it running (`hitl-flow ps`), and is this the \
         machine or --connect endpoint it runs on?"
    );
    Ok(declared::topics(&ports))
}

/// Counts the messages of every key of `flow` for `window` and fills each topic's rate.
fn measure_rates(
    session: &Session,
    flow: &str,
    window: Duration,
    topics: &mut [Topic],
) -> anyhow::Result<()> {
    if window.is_zero() {
        return Ok(());
    }
    let subscriber = session
        .declare_subscriber(format!("hitl/{flow}/**"))
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot subscribe to flow '{flow}': {e}"))?;
    let started = Instant::now();
    let deadline = started + window;
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    while let Ok(Some(sample)) = subscriber.recv_deadline(deadline) {
        let key = sample.key_expr().as_str();
        *counts
            .entry(key.strip_prefix("hitl/").unwrap_or(key).to_owned())
            .or_default() += 1;
    }
    let seconds = started.elapsed().as_secs_f64();
    for topic in topics {
        let count = counts.get(&topic.key).copied().unwrap_or_default();
        topic.rate_hz = Some(count as f64 / seconds);
    }
    Ok(())
}

fn print_table(topics: &[Topic]) {
    let rows: Vec<[String; 5]> = topics
        .iter()
        .map(|t| {
            [
                t.key.clone(),
                t.r#type.clone().unwrap_or_else(|| "?".into()),
                rate_text(t.rate_hz),
                list_text(&t.publishers),
                list_text(&t.subscribers),
            ]
        })
        .collect();
    let header = ["KEY", "TYPE", "RATE", "PUBLISHERS", "SUBSCRIBERS"].map(String::from);
    let widths: Vec<usize> = (0..5)
        .map(|i| {
            rows.iter()
                .chain([&header])
                .map(|r| r[i].chars().count())
                .max()
                .unwrap_or(0)
        })
        .collect();
    for row in [&header].into_iter().chain(rows.iter()) {
        let cells: Vec<String> = row
            .iter()
            .zip(&widths)
            .map(|(cell, width)| format!("{cell:<width$}"))
            .collect();
        println!("{}", cells.join("  ").trim_end());
    }
}

fn rate_text(rate: Option<f64>) -> String {
    rate.map_or_else(|| "-".into(), |hz| format!("{hz:.1} Hz"))
}

fn list_text(items: &[String]) -> String {
    match items.is_empty() {
        true => "-".into(),
        false => items.join(", "),
    }
}
