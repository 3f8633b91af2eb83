//! The main loop and its clock. Device readers and the rate thread feed one bounded channel of
//! [`Update`]s; [`publish_loop`] publishes the newest input on every tick, and at once when a
//! button, the deadman or the e-stop changes. Kept small and separate so that it can move onto
//! the SDK's event loop.

use std::{
    io,
    sync::mpsc::{Receiver, RecvTimeoutError, SyncSender},
    thread::JoinHandle,
    time::Duration,
};

use hitl_runtime::{NodeError, Rate};
use hitl_schemas::HumanInput;

/// Room in the update channel; a full channel blocks the readers (backpressure), never drops.
pub const CHANNEL_CAPACITY: usize = 64;

/// Longest the loop waits before looking at the running flag again (ticks normally wake it).
const WAKE: Duration = Duration::from_millis(100);

/// What the loop hears about.
#[derive(Debug, Clone, PartialEq)]
pub enum Update {
    /// Time to publish (from [`spawn_ticker`]).
    Tick,
    /// The device's state changed.
    Input(HumanInput),
    /// Ctrl-C on the keyboard: stop the flow.
    Interrupted,
    /// The device reader failed and ended: why.
    Failed(String),
}

/// Why [`publish_loop`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// The operator is stopping, or every sender is gone.
    Stopped,
    /// Ctrl-C: the caller restores the terminal and asks the launcher to stop the flow.
    Interrupted,
}

/// Publishes `latest` on every [`Update::Tick`] and updates it from [`Update::Input`],
/// publishing at once when buttons, deadman or e-stop differ from what it was. Returns when
/// `running` turns false, on Ctrl-C, or with the reader's error.
pub fn publish_loop(
    updates: &Receiver<Update>,
    running: &dyn Fn() -> bool,
    latest: &mut HumanInput,
    publish: &mut dyn FnMut(&HumanInput) -> Result<(), NodeError>,
) -> Result<LoopEnd, NodeError> {
    while running() {
        let update = match updates.recv_timeout(WAKE) {
            Ok(update) => update,
            Err(RecvTimeoutError::Timeout) => continue,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        match update {
            Update::Tick => publish(latest)?,
            Update::Input(input) => {
                let urgent = input.buttons != latest.buttons
                    || input.deadman != latest.deadman
                    || input.estop != latest.estop;
                *latest = input;
                if urgent {
                    publish(latest)?;
                }
            }
            Update::Interrupted => return Ok(LoopEnd::Interrupted),
            Update::Failed(why) => return Err(NodeError::Failed(why)),
        }
    }
    Ok(LoopEnd::Stopped)
}

/// Sends [`Update::Tick`] at `rate` until `running` turns false or the receiver is gone.
pub fn spawn_ticker(
    mut rate: Rate,
    updates: SyncSender<Update>,
    running: impl Fn() -> bool + Send + 'static,
) -> io::Result<JoinHandle<()>> {
    std::thread::Builder::new()
        .name("teleop-rate".into())
        .spawn(move || {
            while running() {
                rate.sleep();
                if updates.send(Update::Tick).is_err() {
                    return;
                }
            }
        })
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

    /// Runs the loop over `updates` (then a disconnect) and returns what it published.
    fn run(updates: Vec<Update>) -> (Result<LoopEnd, NodeError>, Vec<HumanInput>) {
        let (tx, rx) = sync_channel(updates.len().max(1));
        for update in updates {
            tx.send(update).unwrap();
        }
        drop(tx);
        let mut published = Vec::new();
        let mut latest = released();
        let end = publish_loop(&rx, &|| true, &mut latest, &mut |input| {
            published.push(input.clone());
            Ok(())
        });
        (end, published)
    }

    #[test]
    fn sticks_are_published_on_ticks_only() {
        let (end, published) = run(vec![
            Update::Input(pushed(0.5)),
            Update::Input(pushed(0.7)),
            Update::Tick,
            Update::Tick,
        ]);
        assert_eq!(end.unwrap(), LoopEnd::Stopped);
        assert_eq!(published, vec![pushed(0.7), pushed(0.7)]);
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
        let (end, _) = run(vec![Update::Failed("keyboard gone".into())]);
        assert!(end.unwrap_err().to_string().contains("keyboard gone"));
    }

    #[test]
    fn the_loop_returns_when_the_operator_stops() {
        let (_tx, rx) = sync_channel::<Update>(1);
        let mut latest = released();
        let end = publish_loop(&rx, &|| false, &mut latest, &mut |_| Ok(())).unwrap();
        assert_eq!(end, LoopEnd::Stopped);
    }

    #[test]
    fn the_ticker_ticks_at_its_rate_and_stops() {
        let (tx, rx) = sync_channel(CHANNEL_CAPACITY);
        let start = std::time::Instant::now();
        let ticker = spawn_ticker(Rate::new(100.0).unwrap(), tx, move || {
            start.elapsed() < Duration::from_millis(300)
        })
        .unwrap();
        ticker.join().unwrap();
        let ticks = rx.try_iter().filter(|u| *u == Update::Tick).count();
        // Loose below: on a busy machine Rate skips late ticks rather than bursting.
        assert!(
            (10..=32).contains(&ticks),
            "{ticks} ticks in 300 ms at 100 Hz"
        );
    }
}
