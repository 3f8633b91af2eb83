//! Which autopilot flies the vehicle, and its flight modes as they travel in `HEARTBEAT`'s
//! `custom_mode` and `MAV_CMD_DO_SET_MODE`: ArduPilot Copter numbers its modes
//! (`GUIDED` = 4, `LAND` = 9); PX4 packs a main mode in bits 16–23 and a sub mode in bits 24–31
//! (`OFFBOARD` = main 6; `AUTO.LAND` = main 4, sub 6).

use schemars::JsonSchema;
use serde::Deserialize;

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Autopilot {
    /// From the vehicle's first HEARTBEAT.
    #[default]
    Auto,
    Px4,
    Ardupilot,
}

/// The modes this driver sets or recognises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// ArduPilot `GUIDED`, PX4 `OFFBOARD`: the companion's setpoints fly the vehicle.
    Guided,
    /// ArduPilot `LAND`, PX4 `AUTO.LAND`.
    Land,
}

const ARDUPILOT_GUIDED: u32 = 4;
const ARDUPILOT_LAND: u32 = 9;
const PX4_MAIN_AUTO: u32 = 4;
const PX4_MAIN_OFFBOARD: u32 = 6;
const PX4_SUB_AUTO_LAND: u32 = 6;

impl Autopilot {
    /// `custom_mode` of a HEARTBEAT in `mode`.
    pub fn custom_mode(self, mode: Mode) -> u32 {
        match (self, mode) {
            (Autopilot::Px4, Mode::Guided) => PX4_MAIN_OFFBOARD << 16,
            (Autopilot::Px4, Mode::Land) => (PX4_MAIN_AUTO << 16) | (PX4_SUB_AUTO_LAND << 24),
            (_, Mode::Guided) => ARDUPILOT_GUIDED,
            (_, Mode::Land) => ARDUPILOT_LAND,
        }
    }

    /// Whether a HEARTBEAT's `custom_mode` is `mode`.
    pub fn is(self, custom_mode: u32, mode: Mode) -> bool {
        match self {
            // PX4: the main mode decides OFFBOARD (its sub mode is 0); AUTO.LAND needs both.
            Autopilot::Px4 if mode == Mode::Guided => {
                (custom_mode >> 16) & 0xff == PX4_MAIN_OFFBOARD
            }
            _ => custom_mode == self.custom_mode(mode),
        }
    }

    /// `MAV_CMD_DO_SET_MODE`'s param2 and param3 (param1 is `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`).
    pub fn set_mode_params(self, mode: Mode) -> (f32, f32) {
        let custom = self.custom_mode(mode);
        match self {
            Autopilot::Px4 => (((custom >> 16) & 0xff) as f32, (custom >> 24) as f32),
            _ => (custom as f32, 0.0),
        }
    }

    /// The autopilot's own command-loss timeout parameter: PX4's offboard loss
    /// (`COM_OF_LOSS_T`, 1.0 s by default; 0 in old releases) or ArduPilot's guided timeout
    /// (`GUID_TIMEOUT`, 3 s).
    pub fn loss_timeout_param(self) -> &'static str {
        match self {
            Autopilot::Px4 => "COM_OF_LOSS_T",
            _ => "GUID_TIMEOUT",
        }
    }

    /// A readable name of a HEARTBEAT's mode.
    pub fn mode_name(self, custom_mode: u32) -> String {
        if self.is(custom_mode, Mode::Guided) {
            return match self {
                Autopilot::Px4 => "OFFBOARD".into(),
                _ => "GUIDED".into(),
            };
        }
        if self.is(custom_mode, Mode::Land) {
            return match self {
                Autopilot::Px4 => "AUTO.LAND".into(),
                _ => "LAND".into(),
            };
        }
        match self {
            Autopilot::Px4 => format!(
                "main {} sub {}",
                (custom_mode >> 16) & 0xff,
                custom_mode >> 24
            ),
            _ => format!("mode {custom_mode}"),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Autopilot::Auto => "auto",
            Autopilot::Px4 => "PX4",
            Autopilot::Ardupilot => "ArduPilot",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_custom_modes() {
        assert_eq!(Autopilot::Ardupilot.custom_mode(Mode::Guided), 4);
        assert_eq!(Autopilot::Ardupilot.custom_mode(Mode::Land), 9);
        assert_eq!(Autopilot::Px4.custom_mode(Mode::Guided), 0x0006_0000);
        assert_eq!(Autopilot::Px4.custom_mode(Mode::Land), 0x0604_0000);
        assert_eq!(Autopilot::Px4.set_mode_params(Mode::Guided), (6.0, 0.0));
        assert_eq!(Autopilot::Px4.set_mode_params(Mode::Land), (4.0, 6.0));
        assert_eq!(
            Autopilot::Ardupilot.set_mode_params(Mode::Guided),
            (4.0, 0.0)
        );
        assert!(Autopilot::Px4.is(0x0006_0000, Mode::Guided));
        assert!(!Autopilot::Px4.is(0x0003_0000, Mode::Guided));
        assert!(!Autopilot::Ardupilot.is(5, Mode::Guided));
    }
}
