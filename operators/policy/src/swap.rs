//! Hot-swap: new models arrive as `policy/load` requests or appear in a watched directory. The
//! loader thread loads, checks and warms each one off the inference path and hands back a
//! [`Verdict`]; the inference loop swaps a ready model in between two inferences and only then
//! answers the request. A refused model leaves the running one in place.

use std::{
    collections::HashSet,
    path::{Path, PathBuf},
    sync::mpsc::{self, RecvTimeoutError},
    time::{Duration, Instant, SystemTime},
};

use hitl_sdk::{Request, RunningFlag};
use serde::Serialize;

use crate::{contract::Contract, error::ModelError, model::Model};

/// How often the watched directory is scanned (a filesystem poll on the loader thread; the
/// inference path never waits for it).
const SCAN_PERIOD: Duration = Duration::from_millis(500);

/// What `hitl-flow policy info` shows; owned and kept current by the inference loop.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Info {
    pub model_id: String,
    pub model_name: String,
    pub source: String,
    pub loaded_at_ns: u64,
    pub contract: String,
    pub swaps: u64,
    pub refusals: u64,
    pub last_refusal: Option<String>,
    /// Feature vectors answered with an action.
    pub inferences: u64,
    /// Feature vectors that got none (too short, not finite, the model failed or answered
    /// NaN): see `respond`.
    pub unanswered: u64,
}

/// The answer to `policy load`.
#[derive(Debug, Clone, Serialize)]
pub struct LoadReply {
    pub ok: bool,
    pub model_id: String,
    pub message: String,
}

impl LoadReply {
    pub fn loaded(model_id: &str) -> LoadReply {
        LoadReply {
            ok: true,
            model_id: model_id.into(),
            message: "loaded; it answers from the next input on".into(),
        }
    }

    pub fn refused(model_id: &str, message: impl Into<String>) -> LoadReply {
        LoadReply {
            ok: false,
            model_id: model_id.into(),
            message: message.into(),
        }
    }
}

/// A candidate model for the loader: its bytes, where it came from, and the request that waits
/// for the verdict (none for a watched file).
#[derive(Debug)]
pub struct Offer {
    pub bytes: Vec<u8>,
    pub source: String,
    pub request: Option<Request>,
}

/// What the loader made of an [`Offer`], for the inference loop to apply and answer.
#[derive(Debug)]
pub enum Verdict {
    /// Loaded, checked and warmed: swap it in, then answer.
    Ready {
        model: Model,
        request: Option<Request>,
    },
    /// Refused with the reason: the running model stays.
    Refused {
        model_id: String,
        source: String,
        reason: ModelError,
        request: Option<Request>,
    },
}

impl Verdict {
    pub fn is_ready(&self) -> bool {
        matches!(self, Verdict::Ready { .. })
    }
}

/// Judges one candidate: loads, checks the contract, probes and warms it (slow).
pub fn judge(contract: &Contract, offer: Offer) -> Verdict {
    let Offer {
        bytes,
        source,
        request,
    } = offer;
    match Model::load(&bytes, contract, &source) {
        Ok(model) => Verdict::Ready { model, request },
        Err(reason) => Verdict::Refused {
            model_id: crate::model::model_id(&bytes),
            source,
            reason,
            request,
        },
    }
}

/// The loader thread's work: offers from the inference loop (a bounded channel) and, with
/// `watch`, the directory's new files; every verdict goes to `deliver`.
pub struct Loader {
    pub contract: Contract,
    pub watch: Option<PathBuf>,
    pub offers: mpsc::Receiver<Offer>,
    pub running: RunningFlag,
}

impl Loader {
    /// Runs until the inference loop drops its end of `offers`, or shutdown. Offers still queued
    /// at shutdown are dropped unanswered (their askers' waits end empty).
    pub fn run(self, deliver: impl Fn(Verdict)) {
        let mut watcher = self.watch.clone().map(Watcher::new);
        // wall clock: the models directory is scanned on the machine's time
        let mut next_scan = Instant::now();
        while self.running.is_running() {
            let offer = if watcher.is_some() {
                match self
                    .offers
                    // wall clock: the models directory is scanned on the machine's time
                    .recv_timeout(next_scan.saturating_duration_since(Instant::now()))
                {
                    Ok(offer) => Some(offer),
                    Err(RecvTimeoutError::Timeout) => None,
                    Err(RecvTimeoutError::Disconnected) => return,
                }
            } else {
                match self.offers.recv() {
                    Ok(offer) => Some(offer),
                    Err(_) => return,
                }
            };
            if !self.running.is_running() {
                return;
            }
            if let Some(offer) = offer {
                deliver(judge(&self.contract, offer));
            }
            // wall clock: the models directory is scanned on the machine's time
            if let Some(w) = watcher.as_mut().filter(|_| Instant::now() >= next_scan) {
                next_scan = Instant::now() + SCAN_PERIOD;
                w.scan(|path, bytes| {
                    let offer = Offer {
                        bytes: bytes.to_vec(),
                        source: path.display().to_string(),
                        request: None,
                    };
                    let verdict = judge(&self.contract, offer);
                    let ready = verdict.is_ready();
                    deliver(verdict);
                    ready
                });
            }
        }
    }
}

/// Picks up new `.onnx` files in a directory: the newest valid one wins.
struct Watcher {
    dir: PathBuf,
    tried: HashSet<(PathBuf, SystemTime)>,
    warned: bool,
}

impl Watcher {
    fn new(dir: PathBuf) -> Watcher {
        Watcher {
            dir,
            tried: HashSet::new(),
            warned: false,
        }
    }

    /// Offers the new files, newest first, until one is accepted (`offer` returns true).
    fn scan(&mut self, mut offer: impl FnMut(&Path, &[u8]) -> bool) {
        let entries = match std::fs::read_dir(&self.dir) {
            Ok(entries) => entries,
            Err(e) => {
                if !self.warned {
                    tracing::warn!("cannot watch {}: {e}", self.dir.display());
                    self.warned = true;
                }
                return;
            }
        };
        let mut fresh: Vec<(SystemTime, PathBuf)> = entries
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|x| x == "onnx"))
            .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
            .filter(|(t, p)| !self.tried.contains(&(p.clone(), *t)))
            .collect();
        fresh.sort_by_key(|entry| std::cmp::Reverse(entry.0));
        let mut loaded = false;
        for (modified, path) in fresh {
            self.tried.insert((path.clone(), modified));
            if loaded {
                continue; // older than the model that just won
            }
            match std::fs::read(&path) {
                Ok(bytes) => loaded = offer(&path, &bytes),
                Err(e) => tracing::warn!("cannot read {}: {e}", path.display()),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scan_offers_the_newest_file_first_and_stops_at_the_first_accepted() {
        let dir = std::env::temp_dir().join(format!("hitl-policy-watch-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let t0 = SystemTime::UNIX_EPOCH + Duration::from_secs(1_000_000);
        for (i, name) in ["old.onnx", "mid.onnx", "new.onnx"].iter().enumerate() {
            let path = dir.join(name);
            std::fs::write(&path, name).unwrap();
            let file = std::fs::File::options().write(true).open(&path).unwrap();
            file.set_modified(t0 + Duration::from_secs(i as u64))
                .unwrap();
        }
        std::fs::write(dir.join("notes.txt"), "not a model").unwrap();
        let mut watcher = Watcher::new(dir.clone());
        let mut offered = Vec::new();
        // The newest is refused, the next accepted: the oldest is never offered.
        watcher.scan(|path, _| {
            offered.push(path.file_name().unwrap().to_string_lossy().into_owned());
            offered.len() == 2
        });
        assert_eq!(offered, ["new.onnx", "mid.onnx"]);
        // Files already tried are not offered again.
        let mut again = 0;
        watcher.scan(|_, _| {
            again += 1;
            true
        });
        assert_eq!(again, 0);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
