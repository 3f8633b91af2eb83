//! Gamepad mappings (`configs/gamepads/*.yaml`): which stick drives which axis and which buttons
//! are the deadman, the episode buttons and the e-stop chord. Controls are named as in gilrs's
//! standard layout, so this module needs no gilrs: a [`PadSnapshot`] is the state of those
//! controls, and [`Mapping::apply`] turns it into `HumanInput` without any I/O.
//!
//! Loaded strictly: an unknown key, an unknown control name or a clash is an error naming the
//! file, the line and the field.

use std::path::{Path, PathBuf};

use hitl_schemas::HumanInput;
use serde::Deserialize;

use crate::shape::Shaping;

/// A gamepad control enum with its YAML names, all its values in order (`ALL`, whose index is the
/// value's discriminant) and `Display` as the YAML name.
macro_rules! controls {
    ($(#[$meta:meta])* $ty:ident { $($variant:ident = $text:literal,)* }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
        pub enum $ty {
            $(#[serde(rename = $text)] $variant,)*
        }

        impl $ty {
            pub const ALL: [$ty; [$($text),*].len()] = [$($ty::$variant),*];

            /// The name mapping files use.
            pub fn name(self) -> &'static str {
                match self {
                    $($ty::$variant => $text,)*
                }
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

controls! {
    /// A gamepad axis, named as in gilrs's standard layout. Sticks: x positive to the right, y
    /// positive pushed up.
    PadAxis {
        LeftStickX = "left_stick_x",
        LeftStickY = "left_stick_y",
        LeftZ = "left_z",
        RightStickX = "right_stick_x",
        RightStickY = "right_stick_y",
        RightZ = "right_z",
        DpadX = "dpad_x",
        DpadY = "dpad_y",
    }
}

controls! {
    /// A gamepad button, named as in gilrs's standard layout (docs/teleop.md has the labels: on an
    /// Xbox pad `left_trigger` is LB and `left_trigger2` is LT).
    PadButton {
        South = "south",
        East = "east",
        North = "north",
        West = "west",
        C = "c",
        Z = "z",
        LeftTrigger = "left_trigger",
        LeftTrigger2 = "left_trigger2",
        RightTrigger = "right_trigger",
        RightTrigger2 = "right_trigger2",
        Select = "select",
        Start = "start",
        Mode = "mode",
        LeftThumb = "left_thumb",
        RightThumb = "right_thumb",
        DpadUp = "dpad_up",
        DpadDown = "dpad_down",
        DpadLeft = "dpad_left",
        DpadRight = "dpad_right",
    }
}

/// The state of every control of a gamepad at one moment: what a backend reports, what the
/// mapping reads. Axes are raw (no dead zone); a control the pad lacks stays 0 / released.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PadSnapshot {
    axes: [f32; PadAxis::ALL.len()],
    buttons: [bool; PadButton::ALL.len()],
}

impl PadSnapshot {
    pub fn axis(&self, axis: PadAxis) -> f32 {
        self.axes[axis as usize]
    }

    pub fn set_axis(&mut self, axis: PadAxis, value: f32) {
        self.axes[axis as usize] = value;
    }

    pub fn button(&self, button: PadButton) -> bool {
        self.buttons[button as usize]
    }

    pub fn set_button(&mut self, button: PadButton, pressed: bool) {
        self.buttons[button as usize] = pressed;
    }

    /// This snapshot with `button` held (for tests and examples).
    pub fn with_button(mut self, button: PadButton) -> Self {
        self.set_button(button, true);
        self
    }

    /// This snapshot with `axis` at `value` (for tests and examples).
    pub fn with_axis(mut self, axis: PadAxis, value: f32) -> Self {
        self.set_axis(axis, value);
        self
    }
}

/// One `HumanInput` axis: the stick axis it reads, optionally inverted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSource {
    pub axis: PadAxis,
    #[serde(default)]
    pub invert: bool,
}

/// Where each `HumanInput` axis comes from (forward, left, up, yaw counter-clockwise: positive
/// is what the vehicle should do when the stick is pushed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxesMapping {
    pub forward: AxisSource,
    pub left: AxisSource,
    pub up: AxisSource,
    pub yaw: AxisSource,
}

#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ButtonsMapping {
    /// `HumanInput::deadman` while held: the human is there (in a rollout the arbiter lets the
    /// policy fly only while it is held).
    pub deadman: PadButton,
    pub start_episode: PadButton,
    pub end_episode: PadButton,
    /// E-stop while all of these are held together (a chord, so it is never pressed by accident).
    pub estop: Vec<PadButton>,
}

/// A gamepad mapping file.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mapping {
    pub axes: AxesMapping,
    pub buttons: ButtonsMapping,
}

#[derive(Debug, thiserror::Error)]
pub enum MappingError {
    #[error("cannot read gamepad mapping {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("gamepad mapping {path}{at}: {message}")]
    Invalid {
        path: PathBuf,
        /// `:line:column` when known.
        at: String,
        message: String,
    },
}

impl Default for Mapping {
    /// The thesis's Xbox layout, exactly `configs/gamepads/xbox.yaml` (a test keeps them equal).
    fn default() -> Self {
        let source = |axis, invert| AxisSource { axis, invert };
        Mapping {
            axes: AxesMapping {
                forward: source(PadAxis::RightStickY, false),
                left: source(PadAxis::RightStickX, true),
                up: source(PadAxis::LeftStickY, false),
                yaw: source(PadAxis::LeftStickX, true),
            },
            buttons: ButtonsMapping {
                deadman: PadButton::RightTrigger2,
                start_episode: PadButton::Start,
                end_episode: PadButton::East,
                estop: vec![
                    PadButton::LeftTrigger,
                    PadButton::RightTrigger,
                    PadButton::Select,
                ],
            },
        }
    }
}

impl Mapping {
    /// Reads and checks a mapping file.
    pub fn load(path: &Path) -> Result<Mapping, MappingError> {
        let text = std::fs::read_to_string(path).map_err(|source| MappingError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(path, &text)
    }

    /// Parses mapping YAML; `path` only names the file in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Mapping, MappingError> {
        let invalid = |at: String, message: String| MappingError::Invalid {
            path: path.to_path_buf(),
            at,
            message,
        };
        let mapping: Mapping = marked_yaml::from_yaml(0, text).map_err(|e| {
            let (at, message) = describe(&e);
            invalid(at, message)
        })?;
        mapping.check(path)?;
        Ok(mapping)
    }

    /// What serde cannot see: clashes between controls (`path` names the file).
    fn check(&self, path: &Path) -> Result<(), MappingError> {
        let clash = |message: String| MappingError::Invalid {
            path: path.to_path_buf(),
            at: String::new(),
            message,
        };
        let a = &self.axes;
        let axes = [
            ("forward", a.forward.axis),
            ("left", a.left.axis),
            ("up", a.up.axis),
            ("yaw", a.yaw.axis),
        ];
        for (i, (name, axis)) in axes.iter().enumerate() {
            if let Some((other, _)) = axes[..i].iter().find(|(_, o)| o == axis) {
                return Err(clash(format!(
                    "axes.{name}: `{axis}` already drives axes.{other}; each axis needs its own \
                     stick axis"
                )));
            }
        }
        let b = &self.buttons;
        if b.estop.is_empty() {
            return Err(clash(
                "buttons.estop: the e-stop chord needs at least one button".into(),
            ));
        }
        for (i, button) in b.estop.iter().enumerate() {
            if b.estop[..i].contains(button) {
                return Err(clash(format!("buttons.estop: `{button}` is listed twice")));
            }
        }
        let singles = [
            ("deadman", b.deadman),
            ("start_episode", b.start_episode),
            ("end_episode", b.end_episode),
        ];
        for (i, (name, button)) in singles.iter().enumerate() {
            if let Some((other, _)) = singles[..i].iter().find(|(_, o)| o == button) {
                return Err(clash(format!(
                    "buttons.{name}: `{button}` is already buttons.{other}"
                )));
            }
        }
        for (name, button) in &singles[1..] {
            if b.estop.contains(button) {
                return Err(clash(format!(
                    "buttons.{name}: `{button}` is part of the e-stop chord, so every e-stop \
                     would also press it"
                )));
            }
        }
        Ok(())
    }

    /// A gamepad's state as `HumanInput`: each axis through the dead zone, inverted if the mapping
    /// says so, scaled by the gain and kept finite in -1..1; the episode buttons in the order of
    /// `HumanInput::BUTTONS`; the deadman held; the e-stop while the whole chord is held.
    pub fn apply(&self, pad: &PadSnapshot, shaping: &Shaping) -> HumanInput {
        let axis = |source: &AxisSource| {
            let sign = if source.invert { -1.0 } else { 1.0 };
            shaping.axis(pad.axis(source.axis), sign)
        };
        let a = &self.axes;
        let b = &self.buttons;
        HumanInput {
            header: Default::default(),
            axes: vec![axis(&a.forward), axis(&a.left), axis(&a.up), axis(&a.yaw)],
            buttons: vec![pad.button(b.start_episode), pad.button(b.end_episode)],
            deadman: pad.button(b.deadman),
            estop: !b.estop.is_empty() && b.estop.iter().all(|&button| pad.button(button)),
            chain: Default::default(),
        }
    }
}

fn describe(error: &marked_yaml::FromYamlError) -> (String, String) {
    match error {
        marked_yaml::FromYamlError::ParseYaml(e) => (String::new(), e.to_string()),
        marked_yaml::FromYamlError::FromNode(e) => {
            let at = e
                .start_mark()
                .map(|m| format!(":{}:{}", m.line(), m.column()))
                .unwrap_or_default();
            (at, e.to_string())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn shipped(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../configs/gamepads")
            .join(name)
    }

    fn xbox_text() -> String {
        std::fs::read_to_string(shipped("xbox.yaml")).unwrap()
    }

    fn error_of(text: &str) -> String {
        Mapping::parse(Path::new("pad.yaml"), text)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn the_builtin_default_is_xbox_yaml() {
        assert_eq!(
            Mapping::load(&shipped("xbox.yaml")).unwrap(),
            Mapping::default()
        );
    }

    #[test]
    fn every_shipped_mapping_loads() {
        for entry in std::fs::read_dir(shipped("")).unwrap() {
            let path = entry.unwrap().path();
            Mapping::load(&path).unwrap_or_else(|e| panic!("{e}"));
        }
    }

    #[test]
    fn thesis_layout_left_stick_climbs_and_yaws_right_stick_translates() {
        let mapping = Mapping::default();
        let shaping = Shaping {
            dead_zone: 0.0,
            gain: 1.0,
        };
        let pad = PadSnapshot::default()
            .with_axis(PadAxis::LeftStickY, 1.0) // left stick up
            .with_axis(PadAxis::LeftStickX, -1.0) // and left
            .with_axis(PadAxis::RightStickY, 0.5) // right stick half up
            .with_axis(PadAxis::RightStickX, 0.25); // and a little right
        let input = mapping.apply(&pad, &shaping);
        assert_eq!(input.axis(HumanInput::UP), 1.0);
        assert_eq!(
            input.axis(HumanInput::YAW),
            1.0,
            "left is counter-clockwise"
        );
        assert_eq!(input.axis(HumanInput::FORWARD), 0.5);
        assert_eq!(
            input.axis(HumanInput::LEFT),
            -0.25,
            "right is negative left"
        );
        assert!(!input.deadman && !input.estop);
        assert_eq!(input.buttons, vec![false, false]);
    }

    #[test]
    fn deadman_and_episode_buttons() {
        let mapping = Mapping::default();
        let pad = PadSnapshot::default()
            .with_button(PadButton::RightTrigger2)
            .with_button(PadButton::Start);
        let input = mapping.apply(&pad, &Shaping::default());
        assert!(input.deadman);
        assert!(input.button(HumanInput::START_EPISODE));
        assert!(!input.button(HumanInput::END_EPISODE));
        let input = mapping.apply(
            &PadSnapshot::default().with_button(PadButton::East),
            &Shaping::default(),
        );
        assert!(!input.deadman && input.button(HumanInput::END_EPISODE));
    }

    #[test]
    fn estop_needs_the_whole_chord() {
        let mapping = Mapping::default();
        let shaping = Shaping::default();
        let two = PadSnapshot::default()
            .with_button(PadButton::LeftTrigger)
            .with_button(PadButton::RightTrigger);
        assert!(!mapping.apply(&two, &shaping).estop);
        let all = two.with_button(PadButton::Select);
        assert!(mapping.apply(&all, &shaping).estop);
    }

    #[test]
    fn dead_zone_and_gain_apply() {
        let mapping = Mapping::default();
        let shaping = Shaping {
            dead_zone: 0.2,
            gain: 0.5,
        };
        let pad = PadSnapshot::default()
            .with_axis(PadAxis::RightStickY, 0.15)
            .with_axis(PadAxis::LeftStickY, 1.0)
            .with_axis(PadAxis::LeftStickX, f32::NAN);
        let input = mapping.apply(&pad, &shaping);
        assert_eq!(input.axis(HumanInput::FORWARD), 0.0);
        assert_eq!(input.axis(HumanInput::UP), 0.5);
        assert_eq!(input.axes[HumanInput::YAW], 0.0);
    }

    #[test]
    fn an_unknown_key_names_file_line_and_key() {
        let text =
            xbox_text().replace("  end_episode: east", "  end_episode: east\n  turbo: north");
        let error = error_of(&text);
        assert!(error.contains("pad.yaml:"), "{error}");
        assert!(error.contains("turbo"), "{error}");
    }

    #[test]
    fn an_unknown_button_names_its_line_and_field() {
        let text = xbox_text().replace("deadman: right_trigger2", "deadman: rt");
        let error = error_of(&text);
        let line = xbox_text()
            .lines()
            .position(|l| l.contains("deadman:"))
            .unwrap()
            + 1;
        assert!(error.contains(&format!("pad.yaml:{line}:")), "{error}");
        assert!(error.contains("buttons.deadman"), "{error}");
        assert!(error.contains("right_trigger2"), "lists the names: {error}");
    }

    #[test]
    fn a_missing_field_is_named() {
        let text = xbox_text().replace("  yaw: { axis: left_stick_x, invert: true }", "");
        let error = error_of(&text);
        assert!(error.contains("yaw"), "{error}");
    }

    #[test]
    fn a_bad_invert_is_refused() {
        let text = xbox_text().replace("invert: true }    # push left: slide", "invert: maybe } #");
        let error = error_of(&text);
        assert!(error.contains("pad.yaml:"), "{error}");
        assert!(error.contains("axes.left.invert"), "{error}");
    }

    #[test]
    fn clashes_are_refused() {
        let text = xbox_text().replace("{ axis: left_stick_y }", "{ axis: right_stick_y }");
        let error = error_of(&text);
        assert!(
            error.contains("axes.up") && error.contains("axes.forward"),
            "{error}"
        );

        let text = xbox_text().replace("end_episode: east", "end_episode: start");
        let error = error_of(&text);
        assert!(error.contains("buttons.end_episode"), "{error}");

        let text = xbox_text().replace("start_episode: start", "start_episode: select");
        let error = error_of(&text);
        assert!(error.contains("e-stop chord"), "{error}");

        let text = xbox_text().replace("estop: [left_trigger, right_trigger, select]", "estop: []");
        assert!(error_of(&text).contains("buttons.estop"));

        let text = xbox_text().replace(
            "estop: [left_trigger, right_trigger, select]",
            "estop: [select, select]",
        );
        assert!(error_of(&text).contains("twice"));
    }

    #[test]
    fn a_missing_file_is_named() {
        let error = Mapping::load(Path::new("/nonexistent/pad.yaml"))
            .unwrap_err()
            .to_string();
        assert!(error.contains("/nonexistent/pad.yaml"), "{error}");
    }

    #[test]
    fn yaml_syntax_errors_name_the_file() {
        let error = error_of("axes: [unclosed");
        assert!(error.contains("pad.yaml"), "{error}");
    }

    /// A device's raw value: a plausible deflection one time in eight, else garbage.
    fn device_value() -> impl Strategy<Value = f32> {
        prop_oneof![1 => -1.0f32..=1.0, 7 => hitl_testkit::hostile_f32()]
    }

    fn any_snapshot() -> impl Strategy<Value = PadSnapshot> {
        (
            proptest::array::uniform8(device_value()),
            proptest::collection::vec(any::<bool>(), PadButton::ALL.len()),
        )
            .prop_map(|(axes, buttons)| {
                let mut pad = PadSnapshot::default();
                for (axis, value) in PadAxis::ALL.into_iter().zip(axes) {
                    pad.set_axis(axis, value);
                }
                for (button, pressed) in PadButton::ALL.into_iter().zip(buttons) {
                    pad.set_button(button, pressed);
                }
                pad
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(10_000))]

        /// Whatever a device reports (NaN, ±inf, subnormals, huge values, any bits) and
        /// whatever the shaping (params are checked, but the core does not rely on it): every
        /// published axis is finite and within -1..1, and the shape is always the same.
        #[test]
        fn any_snapshot_gives_finite_axes_in_range(
            pad in any_snapshot(),
            dead_zone in prop_oneof![0.0f32..1.0, any::<f32>()],
            gain in prop_oneof![0.0f32..=1.0, any::<f32>()],
        ) {
            let input = Mapping::default().apply(&pad, &Shaping { dead_zone, gain });
            prop_assert_eq!(input.axes.len(), HumanInput::AXES.len());
            prop_assert_eq!(input.buttons.len(), HumanInput::BUTTONS.len());
            for a in &input.axes {
                prop_assert!(a.is_finite() && (-1.0..=1.0).contains(a), "{}", a);
            }
        }
    }

    #[test]
    fn snapshot_indices_match_the_lists() {
        for (i, axis) in PadAxis::ALL.into_iter().enumerate() {
            assert_eq!(axis as usize, i);
        }
        for (i, button) in PadButton::ALL.into_iter().enumerate() {
            assert_eq!(button as usize, i);
        }
    }
}
