//! `teleop`: a human at a gamepad or a keyboard, as `HumanInput`. The gamepad (gilrs, behind the
//! cargo feature `gamepad`) uses the thesis's Xbox layout (§4.3.4: left stick = climb and yaw,
//! right stick = forward and sideways) or a mapping file from `configs/gamepads/`; without one,
//! the terminal keyboard flies. Publishes `human` at `rate_hz` (the arbiter reads silence as a
//! lost human) and at once when a button, the deadman or the e-stop changes.
//!
//! Layers: the pure cores ([`mapping`], [`shape`], [`keyboard`]) know no device; the backends
//! (`gamepad`, `terminal`) run on their own threads and send updates over a bounded channel;
//! `publish` is the main loop. It depends on the SDK and schemas only. docs/teleop.md has the
//! layouts, keys, params and behaviour.

mod device;
mod error;
#[cfg(feature = "gamepad")]
mod gamepad;
pub mod keyboard;
pub mod mapping;
mod publish;
pub mod shape;
mod terminal;

use std::{
    path::{Path, PathBuf},
    time::Duration,
};

use hitl_schemas::HumanInput;
use hitl_sdk::{rate_param, Node, NodeError, Operator, Out, ParamsError, PortSpec};
use schemars::JsonSchema;
use serde::Deserialize;

pub use error::TeleopError;
pub use mapping::{Mapping, MappingError, PadAxis, PadButton, PadSnapshot};
pub use shape::Shaping;

use publish::{publish_loop, LoopEnd, Publisher, Update, Updates};

/// Where the sticks come from.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Device {
    /// A gamepad if one is connected, else the terminal keyboard (saying so in one line).
    #[default]
    Auto,
    /// A gamepad; waits for one to connect (publishing released sticks meanwhile). Needs a
    /// hitl-flow built with `--features gamepad`.
    Gamepad,
    /// The keyboard of the terminal `hitl-flow up` runs in.
    Keyboard,
}

#[derive(Debug, Clone, PartialEq, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// `auto` (a gamepad if one is connected, else the keyboard), `gamepad` or `keyboard`.
    pub device: Device,
    /// Gamepad mapping file (see `configs/gamepads/`), relative to the dataflow's directory.
    /// Default: the built-in Xbox layout, the same as `configs/gamepads/xbox.yaml`.
    pub mapping: Option<PathBuf>,
    /// HumanInput messages per second, in (0, 1000]; button changes are also sent at once.
    pub rate_hz: f64,
    /// Stick dead zone as a fraction of full deflection, in [0, 1); the rest is rescaled to the
    /// full range, so the axis grows from 0 at the zone's edge.
    pub dead_zone: f32,
    /// What full stick (or a held key) commands, as a fraction of the vehicle's maximum rates,
    /// in (0, 1].
    pub gain: f32,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            device: Device::Auto,
            mapping: None,
            rate_hz: 50.0,
            dead_zone: 0.1,
            gain: 1.0,
        }
    }
}

/// Why `device: gamepad` cannot work in this build.
pub(crate) const NO_GAMEPAD_SUPPORT: &str = "this hitl-flow has no gamepad support: build it \
    with `--features gamepad` (needs libudev-dev)";

impl Params {
    /// How often HumanInput is published.
    pub fn period(&self) -> Result<Duration, ParamsError> {
        rate_param("rate_hz", self.rate_hz, 1000.0)
    }

    /// The range rules `hitl-flow check` reports and the operator enforces.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let invalid = |path: &str, message: String| ParamsError::Invalid {
            path: path.into(),
            message,
        };
        self.period()?;
        if !(0.0..1.0).contains(&self.dead_zone) {
            return Err(invalid(
                "dead_zone",
                format!(
                    "must be a fraction of full deflection in [0, 1), got {}",
                    self.dead_zone
                ),
            ));
        }
        if !(self.gain > 0.0 && self.gain <= 1.0) {
            return Err(invalid(
                "gain",
                format!(
                    "must be a fraction of the maximum rates in (0, 1], got {}",
                    self.gain
                ),
            ));
        }
        if self.device == Device::Gamepad && !cfg!(feature = "gamepad") {
            return Err(invalid(
                "device",
                format!("{NO_GAMEPAD_SUPPORT}, or use `device: keyboard`"),
            ));
        }
        Ok(())
    }

    /// The mapping the params name (relative paths against `base`), or the built-in one.
    pub fn load_mapping(&self, base: &Path) -> Result<Mapping, ParamsError> {
        match &self.mapping {
            None => Ok(Mapping::default()),
            Some(path) => Mapping::load(&base.join(path)).map_err(|e| ParamsError::Invalid {
                path: "mapping".into(),
                message: e.to_string(),
            }),
        }
    }

    pub fn shaping(&self) -> Shaping {
        Shaping {
            dead_zone: self.dead_zone,
            gain: self.gain,
        }
    }
}

/// The `teleop` operator.
pub struct Teleop;

/// What teleop runs with: its params, checked, the mapping they name, loaded, and the publish
/// period.
pub struct Config {
    params: Params,
    mapping: Mapping,
    period: Duration,
}

const HUMAN: Out<HumanInput> = Out::new("human");

impl Operator for Teleop {
    const KIND: &'static str = "teleop";
    const SUMMARY: &'static str =
        "a human at a gamepad (Xbox layout, or a mapping file) or the terminal keyboard";
    type Params = Params;
    type Config = Config;
    const CONTROL_PATH: bool = true;

    fn inputs() -> Vec<PortSpec> {
        vec![]
    }

    fn outputs() -> Vec<PortSpec> {
        vec![HUMAN.spec()]
    }

    /// The SDK calls this before `run` too, so `run` takes the mapping it loaded.
    fn configure(params: Params, base: &Path) -> Result<Config, ParamsError> {
        params.validate()?;
        Ok(Config {
            mapping: params.load_mapping(base)?,
            period: params.period()?,
            params,
        })
    }

    fn run(node: Node, config: Config) -> Result<(), NodeError> {
        let Config {
            params,
            mapping,
            period,
        } = config;
        let mut human = node.output_for(HUMAN)?;

        let mut events = node.events::<Update>();
        // Ctrl-C, a failed reader and button changes come before the timer.
        let updates_tx = Updates::Loop(events.channel());
        events.timer(period, || Update::Tick)?;
        let flag = node.running_flag();
        let running = move || flag.is_running();
        let source = device::open(
            params.device,
            &mapping,
            params.shaping(),
            Path::new(terminal::DEV_TTY),
            &updates_tx,
            running.clone(),
        )
        .map_err(NodeError::operator)?;
        tracing::debug!("publishing from the {}", source.kind);

        let mut publish = |input: &HumanInput| human.send(input.clone()).map(drop);
        let mut publisher = Publisher {
            latest: shape::released(),
            publish: &mut publish,
            moved_since_tick: false,
        };
        if publish_loop(&mut events, &mut publisher)? == LoopEnd::Interrupted {
            // Ctrl-C in raw mode: give the terminal back first, then ask the launcher to stop
            // the flow, and keep publishing released sticks until it stops this operator too.
            drop(source);
            tracing::info!("Ctrl-C: asking the launcher to stop the flow");
            terminal::interrupt_launcher()
                .map_err(|e| NodeError::operator(TeleopError::Interrupt(e)))?;
            publisher.latest = shape::released();
            publish_loop(&mut events, &mut publisher)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hitl_sdk::parse_params;
    use serde_json::json;

    fn check(params: serde_json::Value) -> Result<(), ParamsError> {
        let params: Params = parse_params(&params)?;
        Teleop::configure(params, Path::new(env!("CARGO_MANIFEST_DIR"))).map(drop)
    }

    #[test]
    fn defaults_check() {
        let params: Params = parse_params(&serde_json::Value::Null).unwrap();
        assert_eq!(params, Params::default());
        check(json!({})).unwrap();
    }

    #[test]
    fn every_range_rule_names_its_param() {
        for (params, path) in [
            (json!({ "rate_hz": 0 }), "rate_hz"),
            (json!({ "rate_hz": -5 }), "rate_hz"),
            (json!({ "rate_hz": 1001 }), "rate_hz"),
            (json!({ "dead_zone": 1.0 }), "dead_zone"),
            (json!({ "dead_zone": -0.1 }), "dead_zone"),
            (json!({ "gain": 0 }), "gain"),
            (json!({ "gain": 1.5 }), "gain"),
            (json!({ "device": "joystick" }), "device"),
            (json!({ "speed": 1 }), "speed"),
        ] {
            let error = check(params.clone()).unwrap_err();
            assert_eq!(error.path(), path, "{params}: {error}");
        }
        check(json!({ "rate_hz": 1000, "dead_zone": 0, "gain": 1 })).unwrap();
        check(json!({ "device": "keyboard", "gain": 0.3 })).unwrap();
    }

    #[test]
    fn gamepad_needs_the_feature() {
        let result = check(json!({ "device": "gamepad" }));
        if cfg!(feature = "gamepad") {
            result.unwrap();
        } else {
            let error = result.unwrap_err();
            assert_eq!(error.path(), "device");
            assert!(error.to_string().contains("--features gamepad"), "{error}");
        }
    }

    #[test]
    fn check_loads_the_mapping_relative_to_the_dataflow() {
        check(json!({ "mapping": "../../configs/gamepads/generic.yaml" })).unwrap();
        let error = check(json!({ "mapping": "nowhere.yaml" })).unwrap_err();
        assert_eq!(error.path(), "mapping");
        assert!(error.to_string().contains("nowhere.yaml"), "{error}");
    }

    #[test]
    fn the_operator_publishes_humaninput_and_reads_nothing() {
        assert!(Teleop::inputs().is_empty());
        assert_eq!(Teleop::outputs(), vec![PortSpec::of::<HumanInput>("human")]);
        let schema = serde_json::to_value(schemars::schema_for!(Params)).unwrap();
        for name in ["device", "mapping", "rate_hz", "dead_zone", "gain"] {
            let doc = &schema["properties"][name]["description"];
            assert!(doc.is_string(), "{name} is documented: {schema}");
        }
    }
}
