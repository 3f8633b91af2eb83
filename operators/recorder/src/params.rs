//! The recorder's params and their rules, checked by `hitl-flow check` and again at start, when
//! the recorder runs with the [`Settings`] they give.

use std::time::Duration;

use hitl_sdk::{seconds_param, ParamsError};
use schemars::JsonSchema;
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(default)]
pub struct Params {
    /// Where runs go, relative to the dataflow's directory: one directory per run inside it.
    pub dir: String,
    /// Seconds between flushes of the open file, in (0, 1]: a killed recorder loses at most
    /// this much (the open chunk).
    pub flush_every_s: f64,
    /// Messages that may wait for the writer thread, 16 to 1 000 000; beyond that a message is
    /// dropped and counted (a slow disk never stalls the flow).
    pub queue: usize,
    /// zstd level of the chunks, 1 (fastest) to 19.
    pub zstd_level: u32,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            dir: "recordings".into(),
            flush_every_s: 1.0,
            queue: 4096,
            zstd_level: 3,
        }
    }
}

/// What the params mean once checked.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Where runs go, as written (the recorder runs in the dataflow's directory).
    pub dir: String,
    pub flush_every: Duration,
    pub queue: usize,
    pub zstd_level: u32,
}

pub fn settings(params: &Params) -> Result<Settings, ParamsError> {
    let invalid = |path: &str, message: String| ParamsError::Invalid {
        path: path.into(),
        message,
    };
    if params.dir.trim().is_empty() {
        return Err(invalid("dir", "must name a directory".into()));
    }
    // Just above 1 s so that `1.0` itself is allowed.
    let flush_range = Duration::from_millis(1)..Duration::from_millis(1001);
    let flush_every = seconds_param("flush_every_s", params.flush_every_s, flush_range)?;
    if !(16..=1_000_000).contains(&params.queue) {
        let message = format!("must be 16 to 1000000 messages, got {}", params.queue);
        return Err(invalid("queue", message));
    }
    if !(1..=19).contains(&params.zstd_level) {
        let message = format!("must be 1 to 19, got {}", params.zstd_level);
        return Err(invalid("zstd_level", message));
    }
    Ok(Settings {
        dir: params.dir.clone(),
        flush_every,
        queue: params.queue,
        zstd_level: params.zstd_level,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    #[test]
    fn each_rule_names_its_field() {
        settings(&Params::default()).unwrap();
        type Spoil = fn(&mut Params);
        let cases: [(Spoil, &str); 7] = [
            (|p| p.dir = " ".into(), "dir"),
            (|p| p.flush_every_s = 0.0, "flush_every_s"),
            (|p| p.flush_every_s = 1.5, "flush_every_s"),
            (|p| p.flush_every_s = f64::NAN, "flush_every_s"),
            (|p| p.queue = 1, "queue"),
            (|p| p.zstd_level = 0, "zstd_level"),
            (|p| p.zstd_level = 22, "zstd_level"),
        ];
        for (spoil, field) in cases {
            let mut params = Params::default();
            spoil(&mut params);
            assert_eq!(settings(&params).unwrap_err().path(), field);
        }
    }
}
