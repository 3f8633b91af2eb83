//! `policy`: runs an ONNX policy on every feature vector with ONNX Runtime and publishes the
//! action — which model answered (sha256 prefix), which input it answers (`input_seq`) and how
//! long inference took. Models are checked against a declared contract whenever they load, and
//! can be swapped while the flow runs (`hitl-flow policy load`, or a watched directory) without
//! missing an input. Until the arbiter exists, `command` can drive the vehicle directly.

pub mod contract;
pub mod model;
pub mod onnxruntime;
mod postprocess;
pub mod swap;

use std::{
    path::PathBuf,
    sync::{mpsc, Arc, Mutex},
    time::Duration,
};

use hitl_runtime::{sdk::ParamsError, Node, NodeError, Operator, PortSpec};
use hitl_schemas::{
    ControlSource, Features, FlightMode, Header, PolicyAction, PolicyInfo, VehicleCommand,
};
use schemars::JsonSchema;
use serde::Deserialize;

pub use contract::{Contract, TensorSpec};
pub use model::Model;
pub use postprocess::{to_command, unit_speed};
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
    /// speed (a fraction of full stick). Absent: use the model's output as it is.
    #[serde(default = "default_unit_speed")]
    pub unit_speed: Option<f32>,
    /// Full action in m/s (forward, left) for `command`: the vehicle's limits.
    #[serde(default = "default_max_velocity")]
    pub max_velocity_m_s: [f64; 2],
    /// Full yaw action in degrees per second for `command`.
    #[serde(default = "default_max_yaw_rate")]
    pub max_yaw_rate_deg_s: f64,
}

fn default_unit_speed() -> Option<f32> {
    Some(0.5)
}
fn default_max_velocity() -> [f64; 2] {
    [1.5, 1.5]
}
fn default_max_yaw_rate() -> f64 {
    90.0
}

pub struct Policy;

impl Operator for Policy {
    const KIND: &'static str = "policy";
    const SUMMARY: &'static str =
        "ONNX policy inference on every feature vector, with a checked contract and hot-swap";
    type Params = Params;

    fn inputs() -> Vec<PortSpec> {
        vec![PortSpec::of::<Features>("features").every()]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![
            PortSpec::of::<PolicyAction>("action"),
            PortSpec::of::<PolicyInfo>("info"),
            PortSpec::of::<VehicleCommand>("command"),
        ]
    }

    /// The start model must be a readable file; one of `model` and `watch` must be set.
    fn check(params: &Params, base: &std::path::Path) -> Result<(), ParamsError> {
        let invalid = |path: &str, message: String| ParamsError::Invalid {
            path: path.into(),
            message,
        };
        match (&params.model, &params.watch) {
            (None, None) => Err(invalid(
                "",
                "set `model:` (an .onnx file) or `watch:` (a directory of them)".into(),
            )),
            (Some(model), _) if !base.join(model).is_file() => Err(invalid(
                "model",
                format!("no such file: {}", base.join(model).display()),
            )),
            _ => Ok(()),
        }
    }

    fn run(node: Node, params: Params) -> Result<(), NodeError> {
        let failed = NodeError::Failed;
        if params.model.is_none() && params.watch.is_none() {
            return Err(failed(
                "params: set `model:` (an .onnx file) or `watch:` (a directory of them)".into(),
            ));
        }
        // Fail early and clearly when ONNX Runtime is missing.
        onnxruntime::environment().map_err(|e| failed(e.to_string()))?;
        let model_path = params.model.as_ref().map(|p| {
            std::fs::canonicalize(p)
                .or_else(|_| std::path::absolute(p))
                .unwrap_or_else(|_| p.clone())
        });
        let mut current = match &model_path {
            Some(path) => {
                let bytes = std::fs::read(path).map_err(|e| {
                    failed(format!("params.model: cannot read {}: {e}", path.display()))
                })?;
                let model = Model::load(&bytes, &params.contract, &path.display().to_string())
                    .map_err(|reason| {
                        failed(format!("params.model: {}: {reason}", path.display()))
                    })?;
                tracing::info!(
                    "model {} from {} ({})",
                    model.id,
                    path.display(),
                    params.contract.describe()
                );
                Some(model)
            }
            None => None,
        };
        let mut features = node.input::<Features>("features")?;
        let mut action_out = node.output::<PolicyAction>("action")?;
        let mut info_out = node.output::<PolicyInfo>("info")?;
        let mut command_out = node.output::<VehicleCommand>("command")?;

        let info = Arc::new(Mutex::new(Info {
            contract: params.contract.describe(),
            ..Info::default()
        }));
        let (swaps_tx, swaps) = mpsc::channel();
        let loader = swap::Loader {
            session: node.session().clone(),
            flow: node.flow().into(),
            operator: node.name().into(),
            contract: params.contract.clone(),
            watch: params.watch.clone(),
            info: Arc::clone(&info),
            swaps: swaps_tx,
            running: node.running_flag(),
        };
        let loader = std::thread::spawn(move || loader.run());
        if let Some(model) = &current {
            publish_info(&mut info_out, &info, model, &params.contract, false)?;
        }

        let input_len = params.contract.input_len();
        while node.is_running() {
            // Swap between two inferences, never during one.
            while let Ok(swap::Swap { model, done }) = swaps.try_recv() {
                publish_info(&mut info_out, &info, &model, &params.contract, true)?;
                current = Some(model);
                let _ = done.send(());
            }
            let Some(f) = features.recv_timeout(Duration::from_millis(20))? else {
                continue;
            };
            let received_ns = hitl_runtime::now_ns();
            let Some(model) = current.as_mut() else {
                continue; // watching, nothing valid yet
            };
            let (action, inference_us) = match (f.valid, f.values.get(..input_len)) {
                (true, Some(input)) => match model.infer_timed(input) {
                    (Ok(raw), us) => (postprocess::unit_speed(&raw, params.unit_speed), us),
                    (Err(e), _) => {
                        tracing::warn!("features {}: {e}; holding still", f.header.seq);
                        (vec![0.0; params.contract.output_len()], 0)
                    }
                },
                (true, None) => {
                    tracing::warn!(
                        "features {} has {} values; the model needs {input_len}; holding still",
                        f.header.seq,
                        f.values.len()
                    );
                    (vec![0.0; params.contract.output_len()], 0)
                }
                // No tag in view: the policy cannot see its target, so it holds still.
                (false, _) => (vec![0.0; params.contract.output_len()], 0),
            };
            if let Ok(mut i) = info.lock() {
                i.inferences += 1;
            }
            command_out.send(VehicleCommand {
                header: Header::default(),
                mode: FlightMode::Velocity,
                velocity: postprocess::to_command(
                    &action,
                    params.max_velocity_m_s,
                    params.max_yaw_rate_deg_s,
                ),
                source: ControlSource::Policy,
            })?;
            action_out.send(PolicyAction {
                header: Header::default(),
                action,
                model_id: model.id.clone(),
                input_seq: f.header.seq,
                inference_us,
                uncertainty: None,
                trace: hitl_schemas::Trace {
                    features_received_ns: received_ns,
                    action_ns: hitl_runtime::now_ns(),
                    ..f.trace
                },
            })?;
        }
        drop(swaps);
        match loader.join() {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(failed(e)),
            Err(_) => Err(failed("the model loader thread panicked".into())),
        }
    }
}

fn publish_info(
    out: &mut hitl_runtime::Output<PolicyInfo>,
    info: &Mutex<Info>,
    model: &Model,
    contract: &Contract,
    swapped: bool,
) -> Result<(), NodeError> {
    if let Ok(mut i) = info.lock() {
        i.model_id = model.id.clone();
        i.model_name = model.name.clone();
        i.source = model.source.clone();
        i.loaded_at_ns = model.loaded_at_ns;
        i.swaps += u64::from(swapped);
    }
    out.send(PolicyInfo {
        header: Header::default(),
        model_id: model.id.clone(),
        model_name: model.name.clone(),
        input_names: vec![contract.input.name.clone()],
        output_names: vec![contract.output.name.clone()],
        loaded_at_ns: model.loaded_at_ns,
        shadow_model_id: None,
    })?;
    Ok(())
}
