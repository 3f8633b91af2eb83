#![doc = include_str!("../README.md")]

mod builtins;
mod camera;
mod camera_rtsp;
mod chain;
mod cpu;
mod exe;
mod flows;
mod gaze;
mod hop;
mod link;
mod link_peer;
mod mavlink;
mod netns;
mod peer;
mod pyflyt;
mod record;
mod stats;
mod takeover;
mod wake;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Measure the SDK's hop against raw Zenoh pub/sub (latency p50/p99, throughput); with a
/// subcommand, the arbiter's override latency, the camera → command chain, the event loop's
/// wake-up, the recorder's soak and headroom, the command's latency between two hosts, an
/// eye tracker's gaze, a camera's frames through the flow, the goto-tag flow on the sim's
/// PyFlyt engine, or the mavlink operator against a pymavlink autopilot.
/// Each prints a Markdown table (docs/benchmarks.md).
///
/// Build with `--release` first, with the hitl-flow the flows run:
/// `cargo build --release -p hitl-flow -p hitl-bench`, then `target/release/hitl-bench`.
#[derive(Debug, Parser)]
#[command(
    name = "hitl-bench",
    version,
    propagate_version = true,
    max_term_width = 100,
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    what: Option<What>,
    #[command(flatten)]
    hop: hop::Args,
}

#[derive(Debug, Subcommand)]
enum What {
    Override(takeover::Args),
    Chain(chain::Args),
    Wake(wake::Args),
    Link(link::Args),
    Record(record::Args),
    Gaze(gaze::Args),
    Camera(camera::Args),
    Pyflyt(pyflyt::Args),
    Mavlink(mavlink::Args),
    // What the benchmarks start: this executable again, as a peer or a flow's operator.
    #[command(hide = true)]
    Peer(peer::Args),
    #[command(hide = true)]
    OverrideProbe(takeover::ProbeArgs),
    #[command(hide = true)]
    ChainProbe(chain::ProbeArgs),
    #[command(hide = true)]
    WakePeer(wake::PeerArgs),
    #[command(hide = true)]
    LinkPeer(link_peer::Args),
    #[command(hide = true)]
    RecordLoad(record::LoadArgs),
    #[command(hide = true)]
    GazeProbe(gaze::ProbeArgs),
    #[command(hide = true)]
    CameraProbe(camera::ProbeArgs),
    #[command(hide = true)]
    PyflytProbe(pyflyt::ProbeArgs),
    #[command(hide = true)]
    MavlinkDriver(mavlink::DriverArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // The tables are often piped (`| head`, `| tee`): end quietly when the reader goes away, as
    // `hitl-flow bench` did.
    restore_default_sigpipe();
    let result = match cli.what {
        None => hop::run(cli.hop),
        Some(What::Override(args)) => takeover::run(args),
        Some(What::Chain(args)) => chain::run(args),
        Some(What::Wake(args)) => wake::run(args),
        Some(What::Link(args)) => link::run(args),
        Some(What::Record(args)) => record::run(args),
        Some(What::Peer(args)) => peer::run(args),
        Some(What::OverrideProbe(args)) => takeover::probe(args),
        Some(What::ChainProbe(args)) => chain::probe(args),
        Some(What::WakePeer(args)) => wake::peer(args),
        Some(What::LinkPeer(args)) => link_peer::run(args),
        Some(What::RecordLoad(args)) => record::load::run(args),
        Some(What::Gaze(args)) => gaze::run(args),
        Some(What::GazeProbe(args)) => gaze::probe(args),
        Some(What::Camera(args)) => camera::run(args),
        Some(What::CameraProbe(args)) => camera::probe(args),
        Some(What::Pyflyt(args)) => pyflyt::run(args),
        Some(What::PyflytProbe(args)) => pyflyt::probe(args),
        Some(What::Mavlink(args)) => mavlink::run(args),
        Some(What::MavlinkDriver(args)) => mavlink::driver(args),
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::from(1)
        }
    }
}

fn restore_default_sigpipe() {
    #[expect(
        unsafe_code,
        reason = "signal(2) is the only way to restore SIGPIPE's default action"
    )]
    // SAFETY: called once at start-up, before any thread exists; SIG_DFL is always valid.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
