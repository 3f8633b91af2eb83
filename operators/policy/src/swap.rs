//! Hot-swap: new models arrive over Zenoh (`hitl-flow policy load`) or appear in a watched
//! directory. This thread loads, checks and warms each one off the inference path, hands it to
//! the inference loop (which swaps between two inferences), and answers with the result. A
//! refused model leaves the running one in place.

use std::{
    collections::HashSet,
    path::{Path, PathBuf},
    sync::{mpsc, Arc, Mutex},
    time::{Duration, Instant, SystemTime},
};

use hitl_runtime::{keys, RunningFlag};
use serde::Serialize;
use zenoh::{query::Query, Session, Wait};

use crate::{contract::Contract, model::Model};

/// A model ready to take over, and how to tell the loader it has.
pub struct Swap {
    pub model: Model,
    pub done: mpsc::Sender<()>,
}

/// What `hitl-flow policy info` shows, kept current by the inference loop and the loader.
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
    pub inferences: u64,
}

/// The answer to `policy load`.
#[derive(Debug, Clone, Serialize)]
pub struct LoadReply {
    pub ok: bool,
    pub model_id: String,
    pub message: String,
}

pub struct Loader {
    pub session: Session,
    pub flow: String,
    pub operator: String,
    pub contract: Contract,
    pub watch: Option<PathBuf>,
    pub info: Arc<Mutex<Info>>,
    pub swaps: mpsc::Sender<Swap>,
    pub running: RunningFlag,
}

impl Loader {
    pub fn run(self) -> Result<(), String> {
        let key = keys::control(&self.flow, &self.operator, keys::POLICY_VERBS);
        let queryable = self
            .session
            .declare_queryable(&key)
            .wait()
            .map_err(|e| format!("cannot declare {key}: {e}"))?;
        let mut watcher = self.watch.clone().map(Watcher::new);
        let mut next_scan = Instant::now();
        while self.running.is_running() {
            match queryable.recv_timeout(Duration::from_millis(100)) {
                Ok(Some(query)) => self.answer(&query),
                Ok(None) => {}
                Err(e) => return Err(format!("policy queryable closed: {e}")),
            }
            if let Some(w) = watcher.as_mut().filter(|_| Instant::now() >= next_scan) {
                next_scan = Instant::now() + Duration::from_millis(500);
                w.scan(|path, bytes| self.offer(bytes, &path.display().to_string()));
            }
        }
        Ok(())
    }

    fn answer(&self, query: &Query) {
        let key = query.key_expr().as_str();
        let verb = |verb: &str| key == keys::control(&self.flow, &self.operator, verb);
        let reply = if verb(keys::POLICY_LOAD) {
            let bytes = query
                .payload()
                .map(|p| p.to_bytes().into_owned())
                .unwrap_or_default();
            serde_json::to_string(&self.offer(&bytes, "hitl-flow policy load"))
        } else if verb(keys::POLICY_INFO) {
            serde_json::to_string(&*self.info.lock().unwrap_or_else(|e| e.into_inner()))
        } else {
            Ok(
                serde_json::json!({ "ok": false, "message": format!("unknown verb in {key}") })
                    .to_string(),
            )
        };
        let reply = reply.unwrap_or_else(|e| {
            serde_json::json!({ "ok": false, "message": e.to_string() }).to_string()
        });
        if let Err(e) = query.reply(query.key_expr().clone(), reply).wait() {
            tracing::warn!("cannot answer {}: {e}", query.key_expr());
        }
    }

    /// Loads a candidate model and hands it over, or refuses it with the reason.
    fn offer(&self, bytes: &[u8], source: &str) -> LoadReply {
        let id = crate::model::model_id(bytes);
        match Model::load(bytes, &self.contract, source) {
            Ok(model) => {
                let (done, acknowledged) = mpsc::channel();
                if self.swaps.send(Swap { model, done }).is_err() {
                    return refused(&id, "the operator is stopping".into());
                }
                // The inference loop swaps between two inferences; wait for it so `policy info`
                // right after a load shows the new model.
                let _ = acknowledged.recv_timeout(Duration::from_secs(2));
                tracing::info!("model {id} from {source} took over");
                LoadReply {
                    ok: true,
                    model_id: id,
                    message: "loaded; it answers from the next input on".into(),
                }
            }
            Err(reason) => {
                tracing::warn!(
                    "model {id} from {source} refused: {reason}; keeping the running model"
                );
                if let Ok(mut info) = self.info.lock() {
                    info.refusals += 1;
                    info.last_refusal = Some(format!("{id}: {reason}"));
                }
                refused(&id, reason)
            }
        }
    }
}

fn refused(id: &str, message: String) -> LoadReply {
    LoadReply {
        ok: false,
        model_id: id.into(),
        message,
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

    fn scan(&mut self, mut offer: impl FnMut(&Path, &[u8]) -> LoadReply) {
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
                Ok(bytes) => loaded = offer(&path, &bytes).ok,
                Err(e) => tracing::warn!("cannot read {}: {e}", path.display()),
            }
        }
    }
}
