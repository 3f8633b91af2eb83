//! The nominal flow's message mix, taken from a recording of it: every message of a stretch of
//! one MCAP file, with its channel and when it arrived. `hitl-bench record`'s synthetic load replays
//! it, faster, so the load has the flow's own types, sizes, contents and timing.

use std::path::{Path, PathBuf};

use anyhow::Context;
use mcap::read::Options;

/// One recorded channel, as the load publishes it again.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Channel {
    /// The load's output name: the topic without its `/`s (`/sim/image` → `sim_image`).
    pub output: String,
    /// The MCAP topic it was recorded under (`/sim/image`).
    pub topic: String,
    /// The message type (the channel's `hitl.type`).
    pub type_name: String,
}

/// One recorded message.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// Since the stretch's first message.
    pub offset_ns: u64,
    /// Index into [`Sample::channels`].
    pub channel: usize,
    /// The message as recorded (JSON; images as Foxglove's image schemas).
    pub data: Vec<u8>,
}

/// A stretch of a recording.
#[derive(Debug, Clone)]
pub struct Sample {
    pub file: PathBuf,
    pub channels: Vec<Channel>,
    /// In arrival order.
    pub messages: Vec<Recorded>,
    /// How long the stretch lasts: the load repeats it after this.
    pub span_ns: u64,
}

impl Sample {
    /// Messages per second at 1× (the recorded rate).
    pub fn messages_per_s(&self) -> f64 {
        self.messages.len() as f64 / (self.span_ns as f64 / 1e9)
    }

    /// Recorded (JSON) bytes per second at 1×.
    pub fn bytes_per_s(&self) -> f64 {
        let bytes: usize = self.messages.iter().map(|m| m.data.len()).sum();
        bytes as f64 / (self.span_ns as f64 / 1e9)
    }

    /// Messages per second of one channel at 1×.
    pub fn rate_hz(&self, channel: usize) -> f64 {
        let count = self
            .messages
            .iter()
            .filter(|m| m.channel == channel)
            .count();
        count as f64 / (self.span_ns as f64 / 1e9)
    }
}

/// The first `span_ns` of `file`'s messages (all of them if the file is shorter), keeping only
/// the channels whose type `keep` accepts.
pub fn read(file: &Path, span_ns: u64, keep: impl Fn(&str) -> bool) -> anyhow::Result<Sample> {
    let bytes = std::fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
    let stream = mcap::MessageStream::new_with_options(&bytes, Options::IgnoreEndMagic.into())
        .with_context(|| format!("{} is not an MCAP file", file.display()))?;
    let mut channels: Vec<Channel> = Vec::new();
    let mut messages = Vec::new();
    let mut first_ns = None;
    let mut last_offset = 0;
    for message in stream {
        // A file whose writer died ends early; what came before counts.
        let Ok(message) = message else { break };
        let Some(type_name) = message.channel.metadata.get("hitl.type") else {
            continue;
        };
        if !keep(type_name) {
            continue;
        }
        let first = *first_ns.get_or_insert(message.log_time);
        let offset_ns = message.log_time.saturating_sub(first);
        if offset_ns >= span_ns {
            break;
        }
        let topic = message.channel.topic.clone();
        let channel = match channels.iter().position(|c| c.topic == topic) {
            Some(index) => index,
            None => {
                channels.push(Channel {
                    output: output_name(&topic),
                    topic,
                    type_name: type_name.clone(),
                });
                channels.len() - 1
            }
        };
        last_offset = offset_ns;
        messages.push(Recorded {
            offset_ns,
            channel,
            data: message.data.into_owned(),
        });
    }
    anyhow::ensure!(
        messages.len() >= 2,
        "{}: fewer than two messages to replay; record the flow for longer (--duration)",
        file.display()
    );
    // A stretch cut at `span_ns` lasts `span_ns`; a shorter file, up to its last message plus
    // the mean gap (so the repeat does not start at the same instant as the last message).
    let gap = last_offset / (messages.len() as u64 - 1);
    let span_ns = span_ns.min(last_offset.saturating_add(gap.max(1)));
    Ok(Sample {
        file: file.to_owned(),
        channels,
        messages,
        span_ns,
    })
}

/// `/sim/image` → `sim_image`: an output name (letters, digits, `_-.`).
pub fn output_name(topic: &str) -> String {
    topic
        .trim_start_matches('/')
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_become_output_names() {
        assert_eq!(output_name("/sim/image"), "sim_image");
        assert_eq!(output_name("/a-b/c.d"), "a-b_c.d");
    }
}
