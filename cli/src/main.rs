//! `hitl-flow`: check, draw and run dataflows; run built-in operators; look into a live flow.
//! Thin by design: parsing and reporting here, the work in `hitl-launch` and the operators.

mod builtins;
mod cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Human-in-the-loop learning on vehicles: a dataflow of operator processes over Zenoh.
///
/// Start with `hitl-flow up dataflows/example.yaml`, then look at it from another terminal with
/// `hitl-flow ps` and `hitl-flow topic echo example/relay/tick`.
#[derive(Debug, Parser)]
#[command(
    name = "hitl-flow",
    version,
    propagate_version = true,
    max_term_width = 100
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    Up(cmd::up::Args),
    Agent(cmd::agent::Args),
    Check(cmd::check::Args),
    Graph(cmd::graph::Args),
    Ps(cmd::ps::Args),
    #[command(subcommand)]
    Topic(cmd::topic::Command),
    Op(cmd::op::Args),
    #[command(subcommand)]
    Policy(cmd::policy::Command),
    #[command(subcommand)]
    Param(cmd::param::Command),
    Estop(cmd::estop::Args),
    Logs(cmd::logs::Args),
    Certs(cmd::certs::Args),
    #[cfg(feature = "recorder")]
    Episodes(cmd::episodes::Args),
    #[cfg(feature = "recorder")]
    Metrics(cmd::metrics::Args),
    #[cfg(feature = "recorder")]
    Export(cmd::export::Args),
    #[cfg(feature = "recorder")]
    Recover(cmd::recover::Args),
    #[cfg(feature = "player")]
    Play(cmd::play::Args),
    Schema(cmd::schema::Args),
    View(cmd::view::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Tools that print (`check`, `topic echo | head`, ...) should end quietly when the reader
    // goes away, as Unix tools do. `up` and operators keep Rust's default and handle write errors.
    if !matches!(
        cli.command,
        Command::Up(_) | Command::Agent(_) | Command::Op(_) | Command::Play(_)
    ) {
        restore_default_sigpipe();
    }
    let result = match cli.command {
        Command::Up(args) => cmd::up::run(args),
        Command::Agent(args) => cmd::agent::run(args),
        Command::Check(args) => cmd::check::run(args),
        Command::Graph(args) => cmd::graph::run(args),
        Command::Ps(args) => cmd::ps::run(args),
        Command::Topic(command) => cmd::topic::run(command),
        Command::Op(args) => return cmd::op::run(args),
        Command::Policy(command) => cmd::policy::run(command),
        Command::Param(command) => cmd::param::run(command),
        Command::Estop(args) => cmd::estop::run(args),
        Command::Logs(args) => cmd::logs::run(args),
        Command::Certs(args) => cmd::certs::run(args),
        #[cfg(feature = "recorder")]
        Command::Episodes(args) => cmd::episodes::run(args),
        #[cfg(feature = "recorder")]
        Command::Metrics(args) => cmd::metrics::run(args),
        #[cfg(feature = "recorder")]
        Command::Export(args) => cmd::export::run(args),
        #[cfg(feature = "recorder")]
        Command::Recover(args) => cmd::recover::run(args),
        #[cfg(feature = "player")]
        Command::Play(args) => cmd::play::run(args),
        Command::Schema(args) => cmd::schema::run(args),
        Command::View(args) => cmd::view::run(args),
    };
    match result {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::from(1)
        }
    }
}

pub(crate) fn restore_default_sigpipe() {
    #[expect(
        unsafe_code,
        reason = "signal(2) is the only way to restore SIGPIPE's default action"
    )]
    // SAFETY: called once at start-up, before any thread exists; SIG_DFL is always valid.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
