//! `up --events json`: what happens to a flow as one JSON object per line, for tests and tools
//! to wait on instead of the wording of log lines. Human lines go to stderr then; stdout carries
//! only these. The shapes are stable: fields are added, never renamed (docs/dataflow.md).

use std::{
    io::Write,
    sync::{Arc, Mutex},
};

use serde::{Deserialize, Serialize};

/// One thing that happened to the flow. Serialised with its name in `"event"`:
/// `{"event":"operator_started","operator":"sim","pid":4242}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum FlowEvent {
    /// `up` hosts (or joined) the router and starts the operators, consumers first.
    FlowStarted {
        flow: String,
        operators: Vec<String>,
    },
    /// A local operator's process was spawned (again after a restart).
    OperatorStarted { operator: String, pid: u32 },
    /// The operator's liveliness token appeared: its node is open and its inputs declared.
    OperatorReady { operator: String },
    /// The operator's liveliness token went away (it exited, or its link did).
    OperatorGone { operator: String },
    /// A local operator's process ended; `restarting` when its restart policy starts it again.
    OperatorExited {
        operator: String,
        code: Option<i32>,
        signal: Option<i32>,
        restarting: bool,
    },
    /// An arbiter started an episode (once per episode, however often it re-sends the start).
    EpisodeStarted {
        operator: String,
        episode: u64,
        kind: String,
    },
    /// A task reported an episode's outcome (what `--episodes N` counts).
    EpisodeEnded {
        operator: String,
        episode: u64,
        outcome: String,
        elapsed_s: f64,
        detail: String,
    },
    /// An arbiter's control tick entered a safety state: `failsafe` or `e_stop`; `episode` is
    /// the one it interrupted (the last its ticks named; 0 when none had begun).
    SafetyState {
        operator: String,
        state: String,
        episode: u64,
    },
    /// `up` stops what still runs, producers first.
    FlowStopping { reason: String },
    /// The flow is over: `clean` is `up`'s exit 0.
    FlowStopped { clean: bool, reason: String },
}

/// Where events go: nowhere (the default), or stdout as JSON lines. Cheap to clone.
#[derive(Debug, Clone, Default)]
pub struct Events {
    /// Held while a line is written; `true` once `flow_stopped` went out: it is the last line,
    /// whatever a thread still following the flow reports after it.
    out: Option<Arc<Mutex<bool>>>,
}

impl Events {
    /// Events as JSON lines on stdout.
    pub fn json_lines() -> Self {
        Events {
            out: Some(Arc::new(Mutex::new(false))),
        }
    }

    /// Whether events are written at all (then human lines move to stderr).
    pub fn enabled(&self) -> bool {
        self.out.is_some()
    }

    pub fn emit(&self, event: &FlowEvent) {
        let Some(lock) = &self.out else { return };
        let Ok(line) = serde_json::to_string(event) else {
            return;
        };
        // One writer at a time, one whole line each: a reader never sees two events in one line.
        let mut stopped = lock.lock().unwrap_or_else(|e| e.into_inner());
        if *stopped {
            return;
        }
        *stopped = matches!(event, FlowEvent::FlowStopped { .. });
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{line}");
        let _ = out.flush();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_round_trip_with_their_name_in_event() {
        let event = FlowEvent::OperatorExited {
            operator: "sim".into(),
            code: Some(3),
            signal: None,
            restarting: true,
        };
        let json = serde_json::to_string(&event).unwrap();
        assert_eq!(
            json,
            r#"{"event":"operator_exited","operator":"sim","code":3,"signal":null,"restarting":true}"#
        );
        assert_eq!(serde_json::from_str::<FlowEvent>(&json).unwrap(), event);
    }
}
