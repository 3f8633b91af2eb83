//! Choosing and starting the device: `auto` tries a gamepad and falls back to the terminal
//! keyboard, saying so in one line.

use std::path::Path;

use crate::{
    error::TeleopError,
    mapping::Mapping,
    publish::Updates,
    shape::Shaping,
    terminal::{self, Terminal},
    Device,
};

/// What keeps the device going: the terminal (restored when this is dropped) in keyboard mode.
/// The reader threads end by themselves when the operator stops.
#[derive(Debug)]
pub struct Source {
    /// `gamepad` or `keyboard`.
    pub kind: &'static str,
    _terminal: Option<Terminal>,
}

/// The one line the keyboard shows when it starts.
pub const KEY_HELP: &str = "keyboard: W/S forward/back, A/D left/right, Up/Down climb/descend, \
    Q/E yaw left/right, Space deadman on/off (starts off), Enter start episode, Backspace end \
    episode, Esc e-stop, Ctrl-C stop the flow";

/// Starts the device `device` asks for, its reader sending to `updates` while `running` says
/// so. `tty` is the terminal for the keyboard (normally `/dev/tty`).
pub fn open<R>(
    device: Device,
    mapping: &Mapping,
    shaping: Shaping,
    tty: &Path,
    updates: &Updates,
    running: R,
) -> Result<Source, TeleopError>
where
    R: Fn() -> bool + Clone + Send + 'static,
{
    let keyboard_help = |source: Source| {
        tracing::info!("{KEY_HELP}");
        source
    };
    match device {
        Device::Keyboard => keyboard(shaping, tty, updates, running).map(keyboard_help),
        Device::Gamepad => match gamepad(mapping, shaping, true, updates, running)? {
            Probe::Found(source) => Ok(source),
            Probe::Missing(why) => Err(TeleopError::NoGamepad { why }),
        },
        Device::Auto => match gamepad(mapping, shaping, false, updates, running.clone())? {
            Probe::Found(source) => Ok(source),
            Probe::Missing(why) => match keyboard(shaping, tty, updates, running) {
                Ok(source) => {
                    tracing::info!(
                        "no gamepad ({why}); using the terminal keyboard \
                         (`device: keyboard` skips the search)"
                    );
                    Ok(keyboard_help(source))
                }
                Err(TeleopError::Terminal(terminal)) => {
                    Err(TeleopError::NothingToFly { why, terminal })
                }
                Err(e) => Err(e),
            },
        },
    }
}

fn keyboard<R>(
    shaping: Shaping,
    tty: &Path,
    updates: &Updates,
    running: R,
) -> Result<Source, TeleopError>
where
    R: Fn() -> bool + Send + 'static,
{
    let terminal = Terminal::open(tty)?;
    terminal::spawn_reader(updates.clone(), running, shaping).map_err(|source| {
        TeleopError::Thread {
            what: "keyboard",
            source,
        }
    })?;
    Ok(Source {
        kind: "keyboard",
        _terminal: Some(terminal),
    })
}

enum Probe {
    #[cfg_attr(
        not(feature = "gamepad"),
        expect(dead_code, reason = "only a gamepad is ever found")
    )]
    Found(Source),
    /// No gamepad to fly with (none connected, gilrs unavailable, or not built in): why.
    Missing(String),
}

#[cfg(feature = "gamepad")]
fn gamepad<R>(
    mapping: &Mapping,
    shaping: Shaping,
    wait_for_pad: bool,
    updates: &Updates,
    running: R,
) -> Result<Probe, TeleopError>
where
    R: Fn() -> bool + Send + 'static,
{
    use crate::gamepad::{spawn_reader, Found};

    let (found, _reader) = spawn_reader(
        mapping.clone(),
        shaping,
        wait_for_pad,
        updates.clone(),
        running,
    )
    .map_err(|source| TeleopError::Thread {
        what: "gamepad",
        source,
    })?;
    let found = found.recv().unwrap_or_else(|_| {
        Found::Unavailable("the gamepad reader ended before it could look".into())
    });
    let source = Source {
        kind: "gamepad",
        _terminal: None,
    };
    Ok(match found {
        Found::Gamepad(name) => {
            tracing::info!("gamepad '{name}'");
            Probe::Found(source)
        }
        Found::NoGamepad if wait_for_pad => {
            tracing::warn!(
                "no gamepad connected; waiting for one (sticks released, deadman off until \
                 then). `device: keyboard` flies with the terminal keyboard"
            );
            Probe::Found(source)
        }
        Found::NoGamepad => Probe::Missing("none connected".into()),
        Found::Unavailable(why) => Probe::Missing(why),
    })
}

#[cfg(not(feature = "gamepad"))]
fn gamepad<R>(
    _mapping: &Mapping,
    _shaping: Shaping,
    _wait_for_pad: bool,
    _updates: &Updates,
    _running: R,
) -> Result<Probe, TeleopError> {
    Ok(Probe::Missing(crate::NO_GAMEPAD_SUPPORT.into()))
}

#[cfg(test)]
mod tests {
    use std::sync::mpsc::sync_channel;

    use super::*;

    fn open_with(device: Device, tty: &str) -> Result<Source, TeleopError> {
        let (tx, _rx) = sync_channel(8);
        let updates = Updates::Channel(tx);
        // Readers that do start end at once.
        open(
            device,
            &Mapping::default(),
            Shaping::default(),
            Path::new(tty),
            &updates,
            || false,
        )
    }

    #[test]
    fn keyboard_without_a_terminal_is_a_clear_error() {
        let error = open_with(Device::Keyboard, "/nonexistent/tty")
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("device: keyboard needs a terminal, and there is none"),
            "{error}"
        );
        assert!(error.contains("/nonexistent/tty"), "{error}");
    }

    #[test]
    fn auto_without_gamepad_or_terminal_says_both() {
        match open_with(Device::Auto, "/dev/null") {
            // A gamepad is plugged into this machine.
            Ok(source) => assert_eq!(source.kind, "gamepad"),
            Err(error) => {
                let error = error.to_string();
                assert!(error.contains("found no gamepad"), "{error}");
                assert!(error.contains("/dev/null is not a terminal"), "{error}");
            }
        }
    }

    #[cfg(not(feature = "gamepad"))]
    #[test]
    fn gamepad_without_the_feature_says_how_to_get_it() {
        let error = open_with(Device::Gamepad, "/dev/null")
            .unwrap_err()
            .to_string();
        assert!(error.contains("--features gamepad"), "{error}");
        assert!(error.contains("device: keyboard"), "{error}");
    }

    #[cfg(feature = "gamepad")]
    #[test]
    fn gamepad_mode_waits_for_a_pad_or_explains_why_it_cannot() {
        match open_with(Device::Gamepad, "/dev/null") {
            Ok(source) => assert_eq!(source.kind, "gamepad"),
            Err(error) => {
                let error = error.to_string();
                assert!(error.contains("device: gamepad: gilrs"), "{error}");
            }
        }
    }
}
