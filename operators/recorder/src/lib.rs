//! `recorder`: every message it is given, written to MCAP — one directory per run, one file per
//! episode and one for what happens between episodes, a run manifest — readable by Foxglove as
//! it is; what it could not write is counted and reported, never silently dropped. Once an
//! episode's file is closed and on disk it says so (`saved`), which the arbiter's `Sleep` waits
//! for. Format and layout: docs/recording.md.
//!
//! The pure core is [`ledger`] (files, episodes, manifest); the format itself — encodings,
//! manifest, sequence gaps — is `hitl_recording`'s; the
//! disk is only touched by the writer thread ([`writer`]).

mod durable;
mod extras;
pub mod ledger;
mod params;
mod shell;
mod subscribe;
pub mod writer;

use std::path::Path;

use hitl_schemas::EpisodeEvent;
use hitl_sdk::{Node, NodeError, Operator, Out, ParamsError, PortSpec};

pub use params::{Params, Settings};

/// Why the recorder stopped.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    #[error(
        "cannot create the run directory under {dir}: {source} — make it writable or give the \
         recorder another `dir`, then start the flow again"
    )]
    RunDir { dir: String, source: std::io::Error },
    /// The disk refused a write: the experiment stops rather than fly unrecorded.
    #[error(
        "recording stopped: cannot write {path}: {error} — free space there (or make it \
         writable) or give the recorder another `dir`, then start the flow again; what was \
         written before is on disk (`hitl-flow recover` the file that was open)"
    )]
    Disk { path: String, error: String },
    #[error("cannot start the writer thread: {0}")]
    Thread(std::io::Error),
    #[error("the writer thread is gone")]
    WriterGone,
    #[error("input '{input}' carries {type_name}, which the recorder cannot decode")]
    UnknownType { input: String, type_name: String },
    #[error("input '{0}' has no declared message type; declare it on the output it comes from")]
    Untyped(String),
}

/// An episode's file is closed and on disk (its inputs are whatever the YAML wires: by name).
const SAVED: Out<EpisodeEvent> = Out::new("saved");

pub struct Recorder;

impl Operator for Recorder {
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Follows;
    const KIND: &'static str = "recorder";
    const SUMMARY: &'static str =
        "writes every message it is given to MCAP files per episode, with a run manifest";
    const ANY_INPUTS: bool = true;
    type Params = Params;
    type Config = Settings;

    fn inputs() -> Vec<PortSpec> {
        Vec::new()
    }

    fn outputs() -> Vec<PortSpec> {
        vec![SAVED.spec()]
    }

    fn configure(params: Params, _base: &Path) -> Result<Settings, ParamsError> {
        params::settings(&params)
    }

    fn run(node: Node, settings: Settings) -> Result<(), NodeError> {
        shell::run(&node, settings)
    }
}
