//! The MAVLink link: one named thread reads the connection and hands every message to the
//! operator's loop (its `Events` channel, bounded); the loop sends through [`Link::send`]. A
//! TCP link that fails is reconnected with backoff (0.25 → 5 s, one line per change); a
//! telemetry log ends once, at its end.

use std::{
    io,
    sync::{
        atomic::{AtomicBool, AtomicU64, Ordering},
        Arc, Mutex, PoisonError,
    },
};

use hitl_sdk::{Backoff, EventSender};
use mavlink::{
    dialects::ardupilotmega::MavMessage, error::MessageReadError, Connection, MavConnection,
    MavHeader, MavlinkVersion,
};

use crate::{url::Url, MavlinkError};

/// This driver's system and component ids: a ground station's system (255), the onboard
/// computer's component (191).
const OURS: MavHeader = MavHeader {
    system_id: 255,
    component_id: 191,
    sequence: 0,
};

/// What the link thread tells the loop.
#[derive(Debug)]
pub enum LinkEvent {
    Message(MavHeader, Box<MavMessage>),
    /// Connected again after a failure.
    Up,
    /// The connection failed or could not be made (its reason); retried.
    Down(String),
    /// The end of a telemetry log.
    Ended,
}

type Shared = Arc<Mutex<Option<Arc<Connection<MavMessage>>>>>;

/// The sending side, and the counts of what could not be read or sent.
pub struct Link {
    connection: Shared,
    stop: Arc<AtomicBool>,
    pub unparsed: Arc<AtomicU64>,
    pub unsent: u64,
}

impl Drop for Link {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
    }
}

impl Link {
    /// Opens `url` (a local device, file or socket that cannot be opened is an error at once; a
    /// TCP peer not answering is retried by the thread) and starts the reading thread.
    pub fn start<E: Send + 'static>(
        url: &Url,
        events: EventSender<E>,
        wrap: fn(LinkEvent) -> E,
    ) -> Result<Link, MavlinkError> {
        let first = match connect(url) {
            Ok(connection) => Some(connection),
            Err(_) if matches!(url, Url::TcpOut(_)) => None,
            Err(source) => {
                return Err(MavlinkError::Open {
                    url: url.to_string(),
                    source,
                })
            }
        };
        let connection: Shared = Arc::new(Mutex::new(first));
        let stop = Arc::new(AtomicBool::new(false));
        let unparsed = Arc::new(AtomicU64::new(0));
        let reader = Reader {
            url: url.clone(),
            connection: Arc::clone(&connection),
            stop: Arc::clone(&stop),
            unparsed: Arc::clone(&unparsed),
            events,
            wrap,
        };
        // Detached: a read blocks until the next datagram, and the process ends with the loop.
        std::thread::Builder::new()
            .name("mavlink-link".into())
            .spawn(move || reader.run())
            .map_err(MavlinkError::Thread)?;
        Ok(Link {
            connection,
            stop,
            unparsed,
            unsent: 0,
        })
    }

    /// Sends `message`; false when there is no connection or it failed (counted).
    pub fn send(&mut self, message: &MavMessage) -> bool {
        let connection = self
            .connection
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone();
        let sent = connection.is_some_and(|c| c.send(&OURS, message).is_ok());
        if !sent {
            self.unsent += 1;
        }
        sent
    }
}

fn connect(url: &Url) -> io::Result<Arc<Connection<MavMessage>>> {
    let mut connection = mavlink::connect::<MavMessage>(&url.address())?;
    connection.set_protocol_version(MavlinkVersion::V2);
    // Autopilots and old logs may still speak MAVLink 1 (a first heartbeat, a tlog): read both.
    connection.set_allow_recv_any_version(true);
    Ok(Arc::new(connection))
}

struct Reader<E> {
    url: Url,
    connection: Shared,
    stop: Arc<AtomicBool>,
    unparsed: Arc<AtomicU64>,
    events: EventSender<E>,
    wrap: fn(LinkEvent) -> E,
}

impl<E> Reader<E> {
    fn run(self) {
        let mut backoff = Backoff::default();
        while !self.stop.load(Ordering::Acquire) {
            let current = self
                .connection
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .clone();
            let connection = match current {
                Some(c) => c,
                None => match connect(&self.url) {
                    Ok(c) => {
                        *self
                            .connection
                            .lock()
                            .unwrap_or_else(PoisonError::into_inner) = Some(Arc::clone(&c));
                        if backoff.recovered() {
                            self.tell(LinkEvent::Up);
                        }
                        c
                    }
                    Err(e) => {
                        let reason = e.to_string();
                        let failed = backoff.failed(&reason);
                        if failed.changed {
                            self.tell(LinkEvent::Down(reason));
                        }
                        std::thread::sleep(failed.wait);
                        continue;
                    }
                },
            };
            match self.read(&connection) {
                Some(reason) => {
                    *self
                        .connection
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner) = None;
                    backoff.lost(&reason);
                    self.tell(LinkEvent::Down(reason));
                }
                None => return,
            }
        }
    }

    /// Reads until the connection fails (its reason) or ends (`None`: a log's end, or stop).
    fn read(&self, connection: &Connection<MavMessage>) -> Option<String> {
        loop {
            if self.stop.load(Ordering::Acquire) {
                return None;
            }
            match connection.recv() {
                Ok((header, message)) => {
                    self.tell(LinkEvent::Message(header, Box::new(message)));
                }
                Err(MessageReadError::Io(e)) if e.kind() == io::ErrorKind::UnexpectedEof => {
                    if matches!(self.url, Url::File(_)) {
                        self.tell(LinkEvent::Ended);
                        return None;
                    }
                    return Some("the peer closed the connection".into());
                }
                Err(MessageReadError::Io(e)) => return Some(e.to_string()),
                Err(_) => {
                    self.unparsed.fetch_add(1, Ordering::Relaxed);
                }
            }
        }
    }

    fn tell(&self, event: LinkEvent) {
        self.events.send((self.wrap)(event));
    }
}
