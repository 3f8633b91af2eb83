//! The main loop. Device readers send [`Update`]s into the operator's SDK event loop, which
//! also carries the publish timer; [`Publisher`] publishes the newest input on every tick, and
//! at once when a button, the deadman or the e-stop changes, or the sticks move after a tick
//! (so a stick override reaches the arbiter without waiting for the next tick).

use hitl_schemas::HumanInput;
use hitl_sdk::{EventSender, Events, NodeError};

use crate::error::TeleopError;

/// What the loop hears about.
#[derive(Debug)]
pub enum Update {
    /// Time to publish (the loop's timer).
    Tick,
    /// The device's state changed.
    Input(HumanInput),
    /// Ctrl-C on the keyboard: stop the flow.
    Interrupted,
    /// The device reader failed and ended: why.
    Failed(TeleopError),
}

/// Where device readers send what they read: the operator's event loop, or a plain channel
/// (tests of a reader on its own).
#[derive(Clone)]
pub enum Updates {
    Loop(EventSender<Update>),
    #[cfg(test)]
    Channel(std::sync::mpsc::SyncSender<Update>),
}

/// The loop is gone: the reader can stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Closed;

impl Updates {
    pub fn send(&self, update: Update) -> Result<(), Closed> {
        match self {
            Updates::Loop(sender) => {
                sender.send(update);
                Ok(())
            }
            #[cfg(test)]
            Updates::Channel(sender) => sender.send(update).map_err(|_| Closed),
        }
    }
}

/// Why [`publish_loop`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// The operator is stopping.
    Stopped,
    /// Ctrl-C: the caller restores the terminal and asks the launcher to stop the flow.
    Interrupted,
}

/// What to publish when, from the updates in order. Pure: `on` says what happened.
pub struct Publisher<'a> {
    pub latest: HumanInput,
    pub publish: &'a mut dyn FnMut(&HumanInput) -> Result<(), NodeError>,
    /// A stick change went out at once since the last tick; further ones until the tick wait
    /// for it. A gamepad reports axes at up to a kilohertz: this keeps teleop at most twice
    /// its tick rate while the first deflection — the one that overrides — goes at once.
    pub moved_since_tick: bool,
}

impl Publisher<'_> {
    /// Handles one update; `Some` when the loop is to end.
    pub fn on(&mut self, update: Update) -> Result<Option<LoopEnd>, NodeError> {
        match update {
            Update::Tick => {
                self.moved_since_tick = false;
                (self.publish)(&self.latest)?;
            }
            Update::Input(input) => {
                let urgent = input.buttons != self.latest.buttons
                    || input.deadman != self.latest.deadman
                    || input.estop != self.latest.estop;
                let moved = input.axes != self.latest.axes;
                self.latest = input;
                if urgent || (moved && !self.moved_since_tick) {
                    self.moved_since_tick |= moved;
                    (self.publish)(&self.latest)?;
                }
            }
            Update::Interrupted => return Ok(Some(LoopEnd::Interrupted)),
            Update::Failed(why) => return Err(NodeError::operator(why)),
        }
        Ok(None)
    }
}

/// Runs `publisher` on every event until shutdown, Ctrl-C or the reader's error.
pub fn publish_loop(
    events: &mut Events<Update>,
    publisher: &mut Publisher<'_>,
) -> Result<LoopEnd, NodeError> {
    while let Some(event) = events.next() {
        if let Some(end) = publisher.on(event.value)? {
            return Ok(end);
        }
    }
    Ok(LoopEnd::Stopped)
}

#[cfg(test)]
pub(crate) mod tests {
    use std::sync::mpsc::sync_channel;

    use super::*;
    use crate::shape::released;

    fn pushed(forward: f32) -> HumanInput {
        let mut input = released();
        input.axes[HumanInput::FORWARD] = forward;
        input
    }

    /// Feeds `updates` to a publisher in order (as the loop would, then shutdown) and returns
    /// what it published.
    fn run(updates: Vec<Update>) -> (Result<LoopEnd, NodeError>, Vec<HumanInput>) {
        let mut published = Vec::new();
        let mut publish = |input: &HumanInput| {
            published.push(input.clone());
            Ok(())
        };
        let mut publisher = Publisher {
            latest: released(),
            publish: &mut publish,
            moved_since_tick: false,
        };
        let mut end = Ok(LoopEnd::Stopped);
        for update in updates {
            match publisher.on(update) {
                Ok(None) => {}
                Ok(Some(e)) => {
                    end = Ok(e);
                    break;
                }
                Err(e) => {
                    end = Err(e);
                    break;
                }
            }
        }
        (end, published)
    }

    #[test]
    fn a_channel_reader_hears_when_the_loop_is_gone() {
        let (tx, rx) = sync_channel(1);
        let updates = Updates::Channel(tx);
        assert_eq!(updates.send(Update::Tick), Ok(()));
        drop(rx);
        assert_eq!(updates.send(Update::Tick), Err(Closed));
    }

    #[test]
    fn the_first_stick_change_after_a_tick_is_published_at_once_the_rest_on_the_tick() {
        let (end, published) = run(vec![
            Update::Input(pushed(0.5)),
            Update::Input(pushed(0.7)),
            Update::Input(pushed(0.7)),
            Update::Tick,
            Update::Input(pushed(0.9)),
            Update::Tick,
            Update::Tick,
        ]);
        assert_eq!(end.unwrap(), LoopEnd::Stopped);
        assert_eq!(
            published,
            vec![
                pushed(0.5),
                pushed(0.7),
                pushed(0.9),
                pushed(0.9),
                pushed(0.9)
            ]
        );
    }

    #[test]
    fn buttons_deadman_and_estop_are_published_at_once() {
        let mut deadman = pushed(0.5);
        deadman.deadman = true;
        let mut start = deadman.clone();
        start.buttons[HumanInput::START_EPISODE] = true;
        let mut estop = released();
        estop.estop = true;
        let (_, published) = run(vec![
            Update::Input(deadman.clone()),
            Update::Input(start.clone()),
            Update::Input(estop.clone()),
        ]);
        assert_eq!(published, vec![deadman, start, estop]);
    }

    #[test]
    fn ctrl_c_and_reader_failures_end_the_loop() {
        let (end, published) = run(vec![Update::Interrupted, Update::Tick]);
        assert_eq!(end.unwrap(), LoopEnd::Interrupted);
        assert!(published.is_empty());
        let gone = std::io::Error::other("keyboard gone");
        let (end, _) = run(vec![Update::Failed(TeleopError::ReadKeys(gone))]);
        let error = end.unwrap_err().to_string();
        assert_eq!(error, "reading the keyboard: keyboard gone");
    }
}
