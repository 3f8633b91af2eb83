//! `policy`: runs an ONNX policy on every feature vector with ONNX Runtime and publishes the
//! action — which model answered (sha256 prefix), which input it answers (`input_seq`) and how
//! long inference took. Models are checked against a declared contract whenever they load, and
//! can be swapped while the flow runs (`hitl-flow policy load`, or a watched directory) without
//! missing an input. The arbiter turns actions into vehicle commands; the policy never commands
//! the vehicle itself. A feature vector the contract cannot feed to the model (too short, not
//! finite), or whose answer is not finite, gets no action: it is counted and warned about
//! ([`Unanswered`]), and the arbiter, hearing nothing, does not let a broken policy fly.
//!
//! One event loop serves the feature vectors, the `policy/load` and `policy/info` verbs and the
//! verdicts of the loader thread, which loads, checks and warms models off the inference path.

pub mod contract;
mod error;
pub mod model;
pub mod onnxruntime;
mod postprocess;
mod respond;
pub mod swap;

use std::{
    path::{Path, PathBuf},
    sync::mpsc::{self, TrySendError},
};

use hitl_schemas::{Features, Header, ModelFile, PolicyAction, PolicyInfo};
use hitl_sdk::{
    keys, Cause, Events, In, Node, NodeError, Operator, Out, Output, ParamsError, PortSpec,
    Rejects, Request,
};
use schemars::JsonSchema;
use serde::Deserialize;

pub use contract::{Contract, TensorSpec};
pub use error::{ContractError, ModelError, PolicyError};
pub use model::Model;
pub use postprocess::unit_speed;
pub use respond::{respond, Answering, Unanswered};
use swap::Verdict;
pub use swap::{Info, LoadReply};

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// The model to start with (relative paths are relative to the dataflow file). Optional
    /// when `watch` is set: the newest valid model there is used.
    #[serde(default)]
    pub model: Option<PathBuf>,
    /// Load new `.onnx` files that appear here; the newest valid one wins.
    #[serde(default)]
    pub watch: Option<PathBuf>,
    /// What every model must take and give.
    #[serde(default)]
    pub contract: Contract,
    /// The thesis's post-processing (§5.2.6): scale the action to a unit vector times this
    /// speed (a fraction of full stick, in (0, 1]). `null`: use the model's output as it is.
    #[serde(default = "default_unit_speed")]
    pub unit_speed: Option<f32>,
}

fn default_unit_speed() -> Option<f32> {
    Some(0.5)
}

pub struct Policy;

const FEATURES: In<Features> = In::every("features");
const ACTION: Out<PolicyAction> = Out::new("action");
const INFO: Out<PolicyInfo> = Out::new("info");
/// Each model as it takes over, file and all: the recorder attaches it.
const MODEL: Out<ModelFile> = Out::new("model");

impl Operator for Policy {
    const CLOCK: hitl_sdk::ClockRole = hitl_sdk::ClockRole::Follows;
    const KIND: &'static str = "policy";
    // The model is trained on the ground station; a policy on the drone gets it from there.
    const SHIPPED_FILES: &'static [&'static str] = &["model"];
    const SUMMARY: &'static str =
        "ONNX policy inference on every feature vector, with a checked contract and hot-swap";
    type Params = Params;
    /// The params themselves once checked: the models they name are loaded in `run` (and
    /// again whenever one is swapped in), not by `hitl-flow check`.
    type Config = Params;

    fn inputs() -> Vec<PortSpec> {
        vec![FEATURES.spec()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![ACTION.spec(), INFO.spec(), MODEL.spec()]
    }

    /// One of `model` and `watch` must be set; the start model must be a file; the contract's
    /// shapes and `unit_speed` in range. The running operator makes the same check first (the
    /// SDK calls it before `run`).
    fn configure(params: Params, base: &std::path::Path) -> Result<Params, ParamsError> {
        let invalid = |path: &str, message: String| ParamsError::Invalid {
            path: path.into(),
            message,
        };
        match (&params.model, &params.watch) {
            (None, None) => {
                return Err(invalid(
                    "",
                    "set `model:` (an .onnx file) or `watch:` (a directory of them)".into(),
                ))
            }
            (Some(model), _) if !base.join(model).is_file() => {
                return Err(invalid(
                    "model",
                    format!("no such file: {}", base.join(model).display()),
                ))
            }
            _ => {}
        }
        params.contract.validate()?;
        match params.unit_speed {
            Some(speed) if !(speed > 0.0 && speed <= 1.0) => Err(invalid(
                "unit_speed",
                format!("must be a fraction of full stick in (0, 1], or null; got {speed}"),
            )),
            _ => Ok(params),
        }
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let failed = NodeError::operator;
        // Fail early and clearly when ONNX Runtime is missing.
        onnxruntime::environment().map_err(|e| failed(PolicyError::from(e)))?;
        let current = match &params.model {
            Some(path) => Some(start_model(path, &params.contract).map_err(failed)?),
            None => None,
        };

        let mut events = node.events::<Event>();
        // The inference path first: a waiting feature vector is never delayed by a verb.
        events.on(FEATURES, Event::Features)?;
        let verdicts = events.channel();
        events.control(keys::POLICY_LOAD, Event::Load)?;
        events.control(keys::POLICY_INFO, Event::Info)?;

        let (offers, offered) = mpsc::sync_channel(LOAD_QUEUE);
        let loader = swap::Loader {
            contract: params.contract.clone(),
            watch: params.watch.clone(),
            offers: offered,
            running: node.running_flag(),
        };
        let loader = std::thread::Builder::new()
            .name("policy-loader".into())
            .spawn(move || loader.run(|verdict| verdicts.send(Event::Verdict(verdict))))
            .map_err(|e| failed(PolicyError::LoaderThread(e)))?;

        let answering = Answering {
            input_len: params.contract.input_len(),
            output_len: params.contract.output_len(),
            unit_speed: params.unit_speed,
        };
        let mut serving = Serving {
            info: Info {
                contract: params.contract.describe(),
                ..Info::default()
            },
            current: None,
            action_out: node.output_for(ACTION)?,
            info_out: node.output_for(INFO)?,
            model_out: node.output_for(MODEL)?,
            offers,
            params,
            answering,
            rejects: Rejects::default(),
        };
        if let Some(model) = current {
            serving.take_over(model, false)?;
        }
        let served = serving.serve(&mut events);
        if let Some(summary) = serving.rejects.summary() {
            tracing::warn!("{summary}");
        }
        // Dropping the offers ends the loader (after the load it may be in).
        drop(serving);
        let joined = loader
            .join()
            .map_err(|_| failed(PolicyError::LoaderPanicked));
        served.and(joined)
    }
}

/// How many `policy/load` requests may wait for the loader; beyond that a request is refused
/// ("busy") rather than blocking the inference loop.
const LOAD_QUEUE: usize = 2;

/// Everything the operator's one loop waits for.
enum Event {
    Features(Features),
    /// A model the loader is done with, ready or refused.
    Verdict(Verdict),
    Load(Request),
    Info(Request),
}

/// Reads, loads and checks the start model (before the loop: a bad one fails the operator).
fn start_model(path: &Path, contract: &Contract) -> Result<Model, PolicyError> {
    // Absolute, so an error names the file wherever the flow was started from.
    let path = std::fs::canonicalize(path)
        .or_else(|_| std::path::absolute(path))
        .unwrap_or_else(|_| path.to_path_buf());
    let bytes = std::fs::read(&path).map_err(|source| PolicyError::ReadModel {
        path: path.clone(),
        source,
    })?;
    let model = Model::load(&bytes, contract, &path.display().to_string()).map_err(|source| {
        PolicyError::Model {
            path: path.clone(),
            source,
        }
    })?;
    tracing::info!(
        "model {} from {} ({})",
        model.id,
        path.display(),
        contract.describe()
    );
    Ok(model)
}

/// The inference loop's state: the running model, its info and the outputs.
struct Serving {
    params: Params,
    info: Info,
    /// None while watching a directory with nothing valid in it yet.
    current: Option<Model>,
    action_out: Output<PolicyAction>,
    info_out: Output<PolicyInfo>,
    model_out: Output<ModelFile>,
    offers: mpsc::SyncSender<swap::Offer>,
    answering: Answering,
    /// Feature vectors that got no action ([`Unanswered`]): a peer or a bad model can make
    /// every frame one, so they are counted and warned about rate-limited.
    rejects: Rejects,
}

impl Serving {
    fn serve(&mut self, events: &mut Events<Event>) -> Result<(), NodeError> {
        while let Some(event) = events.next() {
            match event.value {
                Event::Features(f) => self.infer(f, event.received_ns)?,
                // Between two inferences, never during one.
                Event::Verdict(verdict) => self.apply(verdict)?,
                Event::Load(request) => self.offer(request),
                Event::Info(request) => request.reply(&self.info),
            }
        }
        Ok(())
    }

    fn infer(&mut self, f: Features, received_ns: u64) -> Result<(), NodeError> {
        let Some(model) = self.current.as_mut() else {
            return Ok(()); // watching, nothing valid yet
        };
        let mut inference_us = 0;
        let action = respond(&f, self.answering, |input| {
            let (raw, us) = model.infer_timed(input);
            inference_us = us;
            raw
        });
        let action = match action {
            Ok(action) => action,
            Err(why) => {
                self.info.unanswered = self.info.unanswered.saturating_add(1);
                let seq = f.header.seq;
                self.rejects
                    .reject(FEATURES.name(), format_args!("seq {seq} unanswered: {why}"));
                return Ok(());
            }
        };
        self.info.inferences = self.info.inferences.saturating_add(1);
        let action = PolicyAction {
            header: Header::default(),
            action,
            model_id: model.id.clone(),
            input_seq: f.header.seq,
            inference_us,
            uncertainty: None,
            chain: Default::default(),
        };
        self.action_out
            .send_from(Cause::of(&f, received_ns), action)?;
        Ok(())
    }

    /// Hands a `policy/load` request to the loader, or refuses it at once when the loader is
    /// busy or gone (the inference loop never waits for a load).
    fn offer(&mut self, request: Request) {
        let offer = swap::Offer {
            bytes: request.payload(),
            source: "hitl-flow policy load".into(),
            request: Some(request),
        };
        let (offer, why) = match self.offers.try_send(offer) {
            Ok(()) => return,
            Err(TrySendError::Full(offer)) => (
                offer,
                format!("busy: {LOAD_QUEUE} models are already waiting to load; try again"),
            ),
            Err(TrySendError::Disconnected(offer)) => {
                (offer, "the model loader has stopped".to_owned())
            }
        };
        if let Some(request) = offer.request {
            // No model id: hashing megabytes does not belong on the inference thread.
            request.reply(&LoadReply::refused("", why));
        }
    }

    /// Applies the loader's verdict, then answers the request that asked for it.
    fn apply(&mut self, verdict: Verdict) -> Result<(), NodeError> {
        match verdict {
            Verdict::Ready { model, request } => {
                let id = model.id.clone();
                tracing::info!("model {id} from {} took over", model.source);
                self.take_over(model, true)?;
                if let Some(request) = request {
                    request.reply(&LoadReply::loaded(&id));
                }
            }
            Verdict::Refused {
                model_id,
                source,
                reason,
                request,
            } => {
                tracing::warn!(
                    "model {model_id} from {source} refused: {reason}; keeping the running model"
                );
                self.info.refusals = self.info.refusals.saturating_add(1);
                self.info.last_refusal = Some(format!("{model_id}: {reason}"));
                if let Some(request) = request {
                    request.reply(&LoadReply::refused(&model_id, reason.to_string()));
                }
            }
        }
        Ok(())
    }

    /// Makes `model` the running one and publishes `info`.
    fn take_over(&mut self, model: Model, swapped: bool) -> Result<(), NodeError> {
        let contract = &self.params.contract;
        self.info.model_id = model.id.clone();
        self.info.model_name = model.name.clone();
        self.info.source = model.source.clone();
        self.info.loaded_at_ns = model.loaded_at_ns;
        self.info.swaps = self.info.swaps.saturating_add(u64::from(swapped));
        self.info_out.send(PolicyInfo {
            header: Header::default(),
            model_id: model.id.clone(),
            model_name: model.name.clone(),
            input_names: vec![contract.input.name.clone()],
            output_names: vec![contract.output.name.clone()],
            loaded_at_ns: model.loaded_at_ns,
            shadow_model_id: None,
        })?;
        self.model_out.send(ModelFile {
            header: Header::default(),
            model_id: model.id.clone(),
            model_name: model.name.clone(),
            source: model.source.clone(),
            onnx: model.bytes.clone(),
        })?;
        self.current = Some(model);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use hitl_sdk::parse_params;
    use serde_json::json;

    use super::*;

    fn check(params: serde_json::Value) -> Result<(), ParamsError> {
        Policy::configure(parse_params(&params)?, Path::new(".")).map(drop)
    }

    #[test]
    fn every_rule_names_its_param() {
        check(json!({ "watch": "models" })).unwrap();
        check(json!({ "watch": "models", "unit_speed": null })).unwrap();
        check(json!({ "watch": "models", "unit_speed": 1.0 })).unwrap();
        for (params, path) in [
            (json!({}), ""),
            (json!({ "model": "nowhere.onnx" }), "model"),
            (json!({ "watch": "m", "unit_speed": 0 }), "unit_speed"),
            (json!({ "watch": "m", "unit_speed": 1.5 }), "unit_speed"),
            (json!({ "watch": "m", "unit_speed": -0.5 }), "unit_speed"),
            (
                json!({ "watch": "m", "contract": {
                    "input": { "name": "features", "shape": [1, 0] },
                    "output": { "name": "action", "shape": [1, 3] } } }),
                "contract.input.shape",
            ),
        ] {
            let error = check(params.clone()).unwrap_err();
            assert_eq!(error.path(), path, "{params}: {error}");
        }
    }
}
