//! The gamepad backend (cargo feature `gamepad`): gilrs on its own thread. The thread owns the
//! gilrs context (it need not be `Send`), turns gilrs's view of the active pad into a
//! [`PadSnapshot`] after every burst of events and sends the mapped `HumanInput` when it changes.
//! A pad that disconnects publishes released sticks and no deadman until one is back.

use std::{
    io,
    sync::mpsc::{sync_channel, Receiver},
    thread::JoinHandle,
    time::Duration,
};

use gilrs::{Axis, Button, EventType, GamepadId, Gilrs, GilrsBuilder};
use hitl_schemas::HumanInput;

use crate::{
    mapping::{Mapping, PadAxis, PadButton, PadSnapshot},
    publish::{Update, Updates},
    shape::{released, Shaping},
};

/// Longest wait for a gamepad event before checking whether the operator is stopping.
const POLL: Duration = Duration::from_millis(50);

/// What the reader found when it started.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Found {
    /// A connected gamepad, by name; the reader is running.
    Gamepad(String),
    /// gilrs works but no gamepad is connected. The reader keeps running (and picks up the
    /// first pad to connect) only if asked to wait.
    NoGamepad,
    /// gilrs cannot run here (no udev, unsupported platform): why. The reader has ended.
    Unavailable(String),
}

/// Starts the gamepad reader. The returned receiver gets one [`Found`] as soon as gilrs has
/// looked for pads; with `wait_for_pad` false the reader ends when there is none.
pub fn spawn_reader(
    mapping: Mapping,
    shaping: Shaping,
    wait_for_pad: bool,
    updates: Updates,
    running: impl Fn() -> bool + Send + 'static,
) -> io::Result<(Receiver<Found>, JoinHandle<()>)> {
    let (found_tx, found_rx) = sync_channel(1);
    let reader = std::thread::Builder::new()
        .name("teleop-gamepad".into())
        .spawn(move || {
            let gilrs = match GilrsBuilder::new().with_force_feedback(false).build() {
                Ok(gilrs) => gilrs,
                Err(gilrs::Error::NotImplemented(_)) => {
                    let _ = found_tx.send(Found::Unavailable(
                        "gilrs has no gamepad support on this platform".into(),
                    ));
                    return;
                }
                Err(e) => {
                    let _ = found_tx.send(Found::Unavailable(format!("gilrs cannot start: {e}")));
                    return;
                }
            };
            let active = first_connected(&gilrs);
            let found = match active {
                Some(id) => Found::Gamepad(gilrs.gamepad(id).name().to_owned()),
                None => Found::NoGamepad,
            };
            let _ = found_tx.send(found);
            if active.is_none() && !wait_for_pad {
                return;
            }
            let reader = Reader {
                gilrs,
                active,
                mapping,
                shaping,
            };
            reader.run(&updates, &running);
        })?;
    Ok((found_rx, reader))
}

struct Reader {
    gilrs: Gilrs,
    active: Option<GamepadId>,
    mapping: Mapping,
    shaping: Shaping,
}

impl Reader {
    fn run(mut self, updates: &Updates, running: &dyn Fn() -> bool) {
        let mut sent: Option<HumanInput> = None;
        let mut event: Option<gilrs::Event> = None;
        while running() {
            // Take the whole burst, then report the state once (and once at the start).
            while let Some(e) = event {
                self.note(e.id, e.event);
                event = self.gilrs.next_event();
            }
            let input = self.input();
            if sent.as_ref() != Some(&input) {
                if updates.send(Update::Input(input.clone())).is_err() {
                    return;
                }
                sent = Some(input);
            }
            event = self.gilrs.next_event_blocking(Some(POLL));
        }
    }

    fn note(&mut self, id: GamepadId, event: EventType) {
        match event {
            EventType::Connected if self.active.is_none() => {
                self.active = Some(id);
                tracing::info!("gamepad '{}' connected", self.gilrs.gamepad(id).name());
            }
            EventType::Disconnected if self.active == Some(id) => {
                self.active = first_connected(&self.gilrs);
                match self.active {
                    Some(next) => tracing::warn!(
                        "gamepad disconnected; switching to '{}'",
                        self.gilrs.gamepad(next).name()
                    ),
                    None => tracing::warn!(
                        "gamepad disconnected: sticks released, deadman off until one connects"
                    ),
                }
            }
            _ => {}
        }
    }

    fn input(&self) -> HumanInput {
        let Some(pad) = self.active.and_then(|id| self.gilrs.connected_gamepad(id)) else {
            return released();
        };
        let mut snapshot = PadSnapshot::default();
        for axis in PadAxis::ALL {
            snapshot.set_axis(axis, pad.value(gilrs_axis(axis)));
        }
        for button in PadButton::ALL {
            snapshot.set_button(button, pad.is_pressed(gilrs_button(button)));
        }
        self.mapping.apply(&snapshot, &self.shaping)
    }
}

fn first_connected(gilrs: &Gilrs) -> Option<GamepadId> {
    gilrs.gamepads().next().map(|(id, _)| id)
}

fn gilrs_axis(axis: PadAxis) -> Axis {
    match axis {
        PadAxis::LeftStickX => Axis::LeftStickX,
        PadAxis::LeftStickY => Axis::LeftStickY,
        PadAxis::LeftZ => Axis::LeftZ,
        PadAxis::RightStickX => Axis::RightStickX,
        PadAxis::RightStickY => Axis::RightStickY,
        PadAxis::RightZ => Axis::RightZ,
        PadAxis::DpadX => Axis::DPadX,
        PadAxis::DpadY => Axis::DPadY,
    }
}

fn gilrs_button(button: PadButton) -> Button {
    match button {
        PadButton::South => Button::South,
        PadButton::East => Button::East,
        PadButton::North => Button::North,
        PadButton::West => Button::West,
        PadButton::C => Button::C,
        PadButton::Z => Button::Z,
        PadButton::LeftTrigger => Button::LeftTrigger,
        PadButton::LeftTrigger2 => Button::LeftTrigger2,
        PadButton::RightTrigger => Button::RightTrigger,
        PadButton::RightTrigger2 => Button::RightTrigger2,
        PadButton::Select => Button::Select,
        PadButton::Start => Button::Start,
        PadButton::Mode => Button::Mode,
        PadButton::LeftThumb => Button::LeftThumb,
        PadButton::RightThumb => Button::RightThumb,
        PadButton::DpadUp => Button::DPadUp,
        PadButton::DpadDown => Button::DPadDown,
        PadButton::DpadLeft => Button::DPadLeft,
        PadButton::DpadRight => Button::DPadRight,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_control_has_a_distinct_gilrs_name() {
        let axes: Vec<Axis> = PadAxis::ALL.into_iter().map(gilrs_axis).collect();
        for (i, a) in axes.iter().enumerate() {
            assert!(!axes[..i].contains(a) && *a != Axis::Unknown);
        }
        let buttons: Vec<Button> = PadButton::ALL.into_iter().map(gilrs_button).collect();
        for (i, b) in buttons.iter().enumerate() {
            assert!(!buttons[..i].contains(b) && *b != Button::Unknown);
        }
    }

    /// Wherever the tests run (CI has no gamepad, a container may have no udev), starting the
    /// reader reports what it found instead of panicking or hanging.
    #[test]
    fn the_reader_reports_what_it_found() {
        let (tx, _rx) = sync_channel(8);
        let updates = crate::publish::Updates::Channel(tx);
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let running = {
            let stop = std::sync::Arc::clone(&stop);
            move || !stop.load(std::sync::atomic::Ordering::Relaxed)
        };
        let (found, reader) = spawn_reader(
            Mapping::default(),
            Shaping::default(),
            false,
            updates,
            running,
        )
        .unwrap();
        let found = found.recv_timeout(Duration::from_secs(10)).unwrap();
        eprintln!("gamepad reader found: {found:?}");
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        reader.join().unwrap();
    }
}
