//! One line per event, prefixed with the operator's name in its own colour.

use std::{io::Write, sync::Arc};

use super::{
    events::{Events, FlowEvent},
    log_files::LogFiles,
};

use anstyle::{AnsiColor, Style};

const PALETTE: [AnsiColor; 6] = [
    AnsiColor::Cyan,
    AnsiColor::Green,
    AnsiColor::Yellow,
    AnsiColor::Blue,
    AnsiColor::Magenta,
    AnsiColor::BrightCyan,
];

/// Where operator output and launcher events go (stdout, colours only on a terminal; stderr when
/// stdout carries `--events json`).
#[derive(Debug, Clone)]
pub struct Logs {
    width: usize,
    names: Vec<String>,
    /// The run's log files, when it has them ([`Logs::with_files`]).
    files: Option<Arc<LogFiles>>,
    /// Where else every line goes ([`Logs::with_forward`]): an agent sends them to the GCS.
    forward: Option<Forward>,
    /// The machine-readable stream beside the lines ([`Logs::with_events`]).
    events: Events,
}

/// A receiver of every line, `(name, line)`.
type LineSink = dyn Fn(&str, &str) + Send + Sync;

#[derive(Clone)]
struct Forward(Arc<LineSink>);

impl std::fmt::Debug for Forward {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Forward")
    }
}

/// The prefix of the launcher's own lines.
pub const LAUNCHER: &str = "hitl-flow";

impl Logs {
    pub fn new(names: &[String]) -> Self {
        let width = names
            .iter()
            .map(String::len)
            .chain([LAUNCHER.len()])
            .max()
            .unwrap_or(0);
        Logs {
            width,
            names: names.to_vec(),
            files: None,
            forward: None,
            events: Events::default(),
        }
    }

    /// Also writes every line to the run's log files: each operator's to its own file, the
    /// launcher's to `hitl-flow.log`.
    pub fn with_files(mut self, files: LogFiles) -> Self {
        self.files = Some(Arc::new(files));
        self
    }

    /// Also hands every line, with its name (an operator's id, or `hitl-flow` for the
    /// launcher's own), to `forward` — how an agent streams its operators' logs to the GCS.
    pub fn with_forward(mut self, forward: impl Fn(&str, &str) + Send + Sync + 'static) -> Self {
        self.forward = Some(Forward(Arc::new(forward)));
        self
    }

    /// Also writes [`FlowEvent`]s to `events`; when it is enabled, the lines go to stderr so
    /// that stdout holds events only.
    pub fn with_events(mut self, events: Events) -> Self {
        self.events = events;
        self
    }

    /// Whether `--events json` is on.
    pub fn events_enabled(&self) -> bool {
        self.events.enabled()
    }

    /// Something happened that tools wait on (`up --events json`); a no-op without events.
    pub fn event(&self, event: &FlowEvent) {
        self.events.emit(event);
    }

    /// A line an operator printed.
    pub fn operator(&self, id: &str, line: &str) {
        let index = self.names.iter().position(|n| n == id).unwrap_or(0);
        let style = Style::new().fg_color(Some(PALETTE[index % PALETTE.len()].into()));
        self.print(style, id, line);
    }

    /// An event of the launcher itself.
    pub fn launcher(&self, line: &str) {
        self.print(Style::new().bold(), LAUNCHER, line);
    }

    fn print(&self, style: Style, name: &str, line: &str) {
        if let Some(files) = &self.files {
            files.write(name, line);
        }
        if let Some(Forward(forward)) = &self.forward {
            forward(name, line);
        }
        let width = self.width;
        if self.events.enabled() {
            let _ = writeln!(
                anstream::stderr().lock(),
                "{style}{name:>width$} |{style:#} {line}"
            );
        } else {
            let _ = writeln!(
                anstream::stdout().lock(),
                "{style}{name:>width$} |{style:#} {line}"
            );
        }
    }
}
