//! The capture on its own thread. OpenCV's open and read block — an RTSP open for up to
//! `open_timeout_s`, a V4L2 read for the driver's select timeout — and a Ctrl-C must not wait
//! for them (`up` kills an operator that takes longer than its grace to stop). The loop waits
//! on this thread's frames or the stop, whichever comes first, and a stopped operator leaves
//! the thread behind: the process's exit ends it.

use std::{
    sync::{
        mpsc::{self, Receiver, RecvTimeoutError, SyncSender},
        Arc,
    },
    time::Duration,
};

use hitl_sdk::{NodeError, RunningFlag};

use crate::{
    capture::{Capture, Grabbed, Next},
    CameraError, Config,
};

/// How often a wait for the next frame looks at the stop request: well inside `up`'s grace.
const STOP_POLL: Duration = Duration::from_millis(50);

/// What the capture thread reports, in order: `Opened` (or `Failed`), then frames.
pub(crate) enum Event {
    Opened,
    Frame(Grabbed),
    Skip(String),
    /// A file or directory is done, or a stream ended.
    End,
    Failed(CameraError),
}

/// One opening of the source, read on its own thread.
pub(crate) struct Reader {
    rx: Receiver<Event>,
}

impl Reader {
    /// Opens the source on a new thread.
    pub fn start(config: Arc<Config>) -> Result<Reader, NodeError> {
        // One frame ahead at most: a paced file is read as it plays, not into memory.
        let (tx, rx) = mpsc::sync_channel(1);
        std::thread::Builder::new()
            .name("camera-read".into())
            .spawn(move || read(&config, &tx))
            .map_err(|source| NodeError::Thread {
                what: "camera reader",
                source,
            })?;
        Ok(Reader { rx })
    }

    /// The next event, or `None` once the operator is asked to stop.
    pub fn next(&self, running: &RunningFlag) -> Option<Event> {
        loop {
            match self.rx.recv_timeout(STOP_POLL) {
                Ok(event) => return Some(event),
                Err(RecvTimeoutError::Timeout) if running.is_running() => {}
                Err(RecvTimeoutError::Timeout) => return None,
                // The thread ended without its last word: only a panic in OpenCV's binding.
                Err(RecvTimeoutError::Disconnected) => {
                    return Some(Event::Failed(CameraError::ReaderGone))
                }
            }
        }
    }
}

fn read(config: &Config, tx: &SyncSender<Event>) {
    let mut capture = match Capture::open(config) {
        Ok(capture) => capture,
        Err(e) => {
            let _ = tx.send(Event::Failed(e));
            return;
        }
    };
    if tx.send(Event::Opened).is_err() {
        return;
    }
    loop {
        let event = match capture.next() {
            Ok(Next::Frame(grabbed)) => Event::Frame(grabbed),
            Ok(Next::Skip(reason)) => Event::Skip(reason),
            Ok(Next::End) => Event::End,
            Err(e) => Event::Failed(e),
        };
        let last = matches!(event, Event::End | Event::Failed(_));
        // A receiver gone is a stopped operator (or a source given up on): stop reading.
        if tx.send(event).is_err() || last {
            return;
        }
    }
}
