//! The keyboard backend: the controlling terminal in raw mode, read on its own thread.
//!
//! The launcher starts operators with stdin on `/dev/null` and each in its own process group,
//! so the terminal is found as `/dev/tty` and teleop's group is a background one: reading would
//! stop it with SIGTTIN. [`Terminal::open`] therefore makes teleop's group the terminal's
//! foreground group for as long as it runs, then puts raw mode on (no echo, no line buffering,
//! and Ctrl-C as a key rather than SIGINT) while keeping output processing, so every process's
//! log lines still start at the left margin. Dropping the [`Terminal`] undoes both, on every
//! exit path of the operator.

use std::{
    fs::File,
    io,
    path::{Path, PathBuf},
    thread::JoinHandle,
    time::{Duration, Instant},
};

use crossterm::event::{self, Event};
use rustix::{
    process::Pid,
    termios::{self, OptionalActions, OutputModes},
};

use crate::{
    error::TeleopError,
    keyboard::{action_of, KeyAction, Keyboard},
    publish::{Update, Updates},
    shape::Shaping,
};

/// Where the controlling terminal is.
pub const DEV_TTY: &str = "/dev/tty";

/// Longest wait for a key before checking whether the operator is stopping.
const POLL: Duration = Duration::from_millis(50);

#[derive(Debug, thiserror::Error)]
pub enum TerminalError {
    #[error(
        "device: keyboard needs a terminal, and there is none (cannot open {path}: {source}). \
         Start `hitl-flow up` from a terminal, or use `device: gamepad`"
    )]
    Open { path: PathBuf, source: io::Error },
    #[error(
        "device: keyboard needs a terminal, and {path} is not one. Start `hitl-flow up` from a \
         terminal, or use `device: gamepad`"
    )]
    NotATerminal { path: PathBuf },
    #[error("cannot prepare the terminal {path} for the keyboard: {what}: {source}")]
    Setup {
        path: PathBuf,
        what: &'static str,
        source: io::Error,
    },
}

impl TerminalError {
    /// Just what went wrong, without the advice.
    pub fn why(&self) -> String {
        match self {
            TerminalError::Open { path, source } => {
                format!("cannot open {}: {source}", path.display())
            }
            TerminalError::NotATerminal { path } => format!("{} is not a terminal", path.display()),
            TerminalError::Setup { .. } => self.to_string(),
        }
    }
}

/// The controlling terminal, in raw mode and in the foreground, until dropped.
#[derive(Debug)]
pub struct Terminal {
    tty: File,
    /// The foreground process group before teleop took the terminal, to give it back.
    previous_foreground: Option<Pid>,
    raw: bool,
}

impl Terminal {
    /// Takes the terminal at `path` (normally [`DEV_TTY`]) for keyboard input.
    pub fn open(path: &Path) -> Result<Terminal, TerminalError> {
        let tty = File::options()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|source| TerminalError::Open {
                path: path.to_path_buf(),
                source,
            })?;
        if !termios::isatty(&tty) {
            return Err(TerminalError::NotATerminal {
                path: path.to_path_buf(),
            });
        }
        let setup = |what| {
            move |source: io::Error| TerminalError::Setup {
                path: path.to_path_buf(),
                what,
                source,
            }
        };
        ignore_background_terminal_signals();
        let mut terminal = Terminal {
            tty,
            previous_foreground: None,
            raw: false,
        };
        // From here on an error drops `terminal`, which undoes what was done.
        let foreground = termios::tcgetpgrp(&terminal.tty)
            .map_err(io::Error::from)
            .map_err(setup("reading its foreground process group"))?;
        let ours = rustix::process::getpgrp();
        if foreground != ours {
            termios::tcsetpgrp(&terminal.tty, ours)
                .map_err(io::Error::from)
                .map_err(setup("taking the foreground"))?;
            terminal.previous_foreground = Some(foreground);
        }
        crossterm::terminal::enable_raw_mode().map_err(setup("entering raw mode"))?;
        terminal.raw = true;
        // Raw mode also turns off output processing: "\n" would no longer return the carriage
        // and the launcher's log lines would march across the screen. Keep it on.
        let mut modes = termios::tcgetattr(&terminal.tty)
            .map_err(io::Error::from)
            .map_err(setup("reading its modes"))?;
        modes.output_modes |= OutputModes::OPOST | OutputModes::ONLCR;
        termios::tcsetattr(&terminal.tty, OptionalActions::Now, &modes)
            .map_err(io::Error::from)
            .map_err(setup("keeping output processing"))?;
        Ok(terminal)
    }
}

impl Drop for Terminal {
    fn drop(&mut self) {
        if self.raw {
            // Restores the modes from before raw mode, output processing included.
            let _ = crossterm::terminal::disable_raw_mode();
        }
        if let Some(group) = self.previous_foreground.take() {
            // Fails only if that group is gone; then there is nobody to give it back to.
            let _ = termios::tcsetpgrp(&self.tty, group);
        }
    }
}

/// Lets a background process group take the terminal (SIGTTOU) and makes a read after losing
/// it fail with EIO (SIGTTIN) instead of silently stopping the operator.
#[expect(
    unsafe_code,
    reason = "signal(2) is the only way to ignore a signal; neither std nor rustix wraps it safely"
)]
fn ignore_background_terminal_signals() {
    // SAFETY: SIG_IGN installs no handler code, so nothing runs in signal context; these two
    // signals are nobody else's business in this process.
    unsafe {
        libc::signal(libc::SIGTTOU, libc::SIG_IGN);
        libc::signal(libc::SIGTTIN, libc::SIG_IGN);
    }
}

/// Asks the flow to stop the way Ctrl-C would have without raw mode: SIGINT to the launcher
/// (teleop's parent), which stops every operator, teleop included.
pub fn interrupt_launcher() -> io::Result<()> {
    let parent = rustix::process::getppid()
        .ok_or_else(|| io::Error::other("teleop has no parent process to ask"))?;
    rustix::process::kill_process(parent, rustix::process::Signal::INT).map_err(io::Error::from)
}

/// Starts the thread that reads keys and sends the keyboard's `HumanInput` whenever it changes
/// (on a key, or when a held key times out). It ends on Ctrl-C (after sending
/// [`Update::Interrupted`]), on a read error (after [`Update::Failed`]), when the operator stops
/// or when the receiver is gone.
pub fn spawn_reader(
    updates: Updates,
    running: impl Fn() -> bool + Send + 'static,
    shaping: Shaping,
) -> io::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("teleop-keyboard".into())
        .spawn(move || {
            let end = read_keys(&updates, &running, &shaping);
            if let Err(update) = end {
                let _ = updates.send(update);
            }
        })
}

fn read_keys(
    updates: &Updates,
    running: &dyn Fn() -> bool,
    shaping: &Shaping,
) -> Result<(), Update> {
    let failed = |e: io::Error| Update::Failed(TeleopError::ReadKeys(e));
    let mut keyboard = Keyboard::default();
    let mut sent = None;
    while running() {
        let wait = keyboard
            .next_expiry(Instant::now())
            .map_or(POLL, |d| d.min(POLL) + Duration::from_millis(1));
        if event::poll(wait).map_err(failed)? {
            if let Event::Key(key) = event::read().map_err(failed)? {
                match action_of(&key) {
                    Some(KeyAction::Interrupt) => return Err(Update::Interrupted),
                    Some(action) => {
                        if let Some(on) = keyboard.handle(action, Instant::now()) {
                            tracing::info!("deadman {}", if on { "on" } else { "off" });
                        }
                    }
                    None => {}
                }
            }
        }
        let input = keyboard.input(Instant::now(), shaping);
        if sent.as_ref() != Some(&input) {
            if updates.send(Update::Input(input.clone())).is_err() {
                return Ok(());
            }
            sent = Some(input);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_terminal_is_a_clear_error() {
        let error = Terminal::open(Path::new("/nonexistent/tty"))
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("device: keyboard needs a terminal"),
            "{error}"
        );
        assert!(error.contains("/nonexistent/tty"), "{error}");
        assert!(error.contains("device: gamepad"), "{error}");
    }

    #[test]
    fn a_file_that_is_not_a_terminal_is_a_clear_error() {
        let error = Terminal::open(Path::new("/dev/null"))
            .unwrap_err()
            .to_string();
        assert!(error.contains("/dev/null is not one"), "{error}");
    }

    /// The real `/dev/tty` in a process with no controlling terminal (`setsid`), as under a
    /// service manager or a CI runner: an error, not a panic or a hang.
    #[test]
    fn without_a_controlling_terminal_dev_tty_is_a_clear_error() {
        const CHILD: &str = "HITL_TELEOP_TEST_NO_TTY";
        if std::env::var_os(CHILD).is_some() {
            match Terminal::open(Path::new(DEV_TTY)) {
                Ok(_) => println!("RESULT: opened"),
                Err(e) => println!("RESULT: {e}"),
            }
            return;
        }
        let exe = std::env::current_exe().unwrap();
        let output = std::process::Command::new("setsid")
            .arg("--wait")
            .arg(exe)
            .args([
                "--exact",
                "terminal::tests::without_a_controlling_terminal_dev_tty_is_a_clear_error",
                "--nocapture",
            ])
            .env(CHILD, "1")
            .stdin(std::process::Stdio::null())
            .output();
        let Ok(output) = output else {
            eprintln!("no `setsid` on this machine; skipped");
            return;
        };
        let stdout = String::from_utf8_lossy(&output.stdout);
        let result = stdout
            .lines()
            .find_map(|l| l.strip_prefix("RESULT: "))
            .unwrap_or_else(|| {
                panic!(
                    "child said nothing: {stdout}{}",
                    String::from_utf8_lossy(&output.stderr)
                )
            });
        assert!(
            result.contains("device: keyboard needs a terminal, and there is none"),
            "{result}"
        );
        assert!(result.contains(DEV_TTY), "{result}");
    }
}
