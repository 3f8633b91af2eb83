//! Every range and consistency rule of the expert's params, in one place: [`settings`] runs them
//! for `hitl-flow check` (which reports the field with its file and line) and, through the SDK,
//! before `run`, which gets the [`Settings`] it made. Durations are made fallibly, so a bad
//! value is an error naming the field, never a panic.

use std::time::Duration;

use hitl_sdk::{rate_param, seconds_param, ParamsError};

use crate::{gaze::GazeConfig, pilot::Style, supervisor::Thresholds, Params};

/// A gamepad reports at a few hundred Hz at most.
const MAX_STICK_HZ: f64 = 1_000.0;
/// Distances beyond this (m) are no room the pilot flies in.
const MAX_DISTANCE_M: f64 = 1e6;

/// The pilot's settings, converted from the params.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    pub style: Style,
    /// Misjudgement, standard deviations (radians, metres).
    pub bearing_noise_rad: f64,
    pub lateral_noise_m: f64,
    pub seed: u64,
    /// The pilot acts on what it saw this long ago.
    pub reaction_ns: u64,
    /// In rollouts: take over when the policy drifts (else only watch).
    pub supervise: bool,
    pub thresholds: Thresholds,
    /// Keep this far from obstacles (0: ignore them when flying).
    pub clearance_m: f64,
}

/// What the operator runs with: the pilot's settings and how often it reports its sticks.
#[derive(Debug, Clone)]
pub struct Settings {
    pub pilot: Config,
    pub stick_period: Duration,
    /// The scripted gaze's period and settings; `None` without gaze (`gaze_hz: 0`).
    pub gaze: Option<(Duration, GazeConfig)>,
}

/// Checks every rule; the operator's settings when all hold.
pub(crate) fn settings(params: &Params) -> Result<Settings, ParamsError> {
    let (pilot, stick_period) = config(params)?;
    Ok(Settings {
        pilot,
        stick_period,
        gaze: gaze(params)?,
    })
}

/// Gaze samples per second at most: the fastest research trackers sample at 2 kHz.
const MAX_GAZE_HZ: f64 = 2_000.0;

/// The scripted gaze's rules; `None` for `gaze_hz: 0`.
fn gaze(params: &Params) -> Result<Option<(Duration, GazeConfig)>, ParamsError> {
    if params.gaze_hz == 0.0 {
        return Ok(None);
    }
    let period = rate_param("gaze_hz", params.gaze_hz, MAX_GAZE_HZ)?;
    if !(0.0..=0.5).contains(&params.gaze_noise) {
        return Err(ParamsError::invalid(
            "gaze_noise",
            format!(
                "must be in [0, 0.5] (image widths), got {}",
                params.gaze_noise
            ),
        ));
    }
    if !(0.0..=10.0).contains(&params.blink_rate_hz) {
        return Err(ParamsError::invalid(
            "blink_rate_hz",
            format!(
                "must be blinks per second in [0, 10], got {}",
                params.blink_rate_hz
            ),
        ));
    }
    let camera = &params.camera;
    for (field, pixels) in [
        ("camera.width", camera.width),
        ("camera.height", camera.height),
    ] {
        if !(1..=100_000).contains(&pixels) {
            return Err(ParamsError::invalid(
                field,
                format!("must be pixels in [1, 100000], got {pixels}"),
            ));
        }
    }
    for (field, value) in [
        ("camera.fx", Some(camera.fx)),
        ("camera.fy", Some(camera.fy)),
        ("camera.cx", camera.cx),
        ("camera.cy", camera.cy),
    ] {
        if value.is_some_and(|v| !(v.is_finite() && v > 0.0 && v < 1e6)) {
            return Err(ParamsError::invalid(
                field,
                format!("must be pixels in (0, 1e6), got {value:?}"),
            ));
        }
    }
    if !(-90.0..=90.0).contains(&camera.pitch_down_deg) {
        return Err(ParamsError::invalid(
            "camera.pitch_down_deg",
            format!(
                "must be degrees in [-90, 90], got {}",
                camera.pitch_down_deg
            ),
        ));
    }
    Ok(Some((
        period,
        GazeConfig {
            camera: camera.params(),
            noise: params.gaze_noise,
            blink_rate_hz: params.blink_rate_hz,
            seed: params.seed,
        },
    )))
}

/// Checks every rule; the pilot's settings and the stick period when all hold.
pub(crate) fn config(params: &Params) -> Result<(Config, Duration), ParamsError> {
    let stick_period = rate_param("rate_hz", params.rate_hz, MAX_STICK_HZ)?;
    let reaction_ns = nanos("reaction_s", params.reaction_s)?;
    let handback_after_ns = nanos("handback_s", params.handback_s)?;
    // Written so that NaN fails too.
    if !(params.gain > 0.0 && params.gain <= 1.0) {
        return Err(ParamsError::invalid(
            "gain",
            format!("must be in (0, 1], got {}", params.gain),
        ));
    }
    for (field, degrees) in [
        ("bearing_noise_deg", params.bearing_noise_deg),
        ("yaw_deadband_deg", params.yaw_deadband_deg),
        ("forward_cone_deg", params.forward_cone_deg),
        ("takeover_bearing_deg", params.takeover_bearing_deg),
        ("handback_bearing_deg", params.handback_bearing_deg),
    ] {
        if !(0.0..=180.0).contains(&degrees) {
            return Err(ParamsError::invalid(
                field,
                format!("must be degrees in [0, 180], got {degrees}"),
            ));
        }
    }
    for (field, metres) in [
        ("lateral_noise_m", params.lateral_noise_m),
        ("lateral_deadband_m", params.lateral_deadband_m),
        ("takeover_obstacle_m", params.takeover_obstacle_m),
        ("clearance_m", params.clearance_m),
    ] {
        if !(0.0..=MAX_DISTANCE_M).contains(&metres) {
            return Err(ParamsError::invalid(
                field,
                format!("must be metres in [0, {MAX_DISTANCE_M}], got {metres}"),
            ));
        }
    }
    if params.handback_bearing_deg >= params.takeover_bearing_deg {
        return Err(ParamsError::invalid(
            "handback_bearing_deg",
            format!(
                "must be smaller than takeover_bearing_deg ({}), or the pilot would hand back \
                 as soon as it took over",
                params.takeover_bearing_deg
            ),
        ));
    }
    let config = Config {
        style: Style {
            gain: params.gain,
            yaw_deadband: params.yaw_deadband_deg.to_radians(),
            forward_cone: params.forward_cone_deg.to_radians(),
            lateral_deadband: params.lateral_deadband_m,
        },
        bearing_noise_rad: params.bearing_noise_deg.to_radians(),
        lateral_noise_m: params.lateral_noise_m,
        seed: params.seed,
        reaction_ns,
        supervise: params.supervise,
        thresholds: Thresholds {
            takeover_bearing: params.takeover_bearing_deg.to_radians(),
            handback_bearing: params.handback_bearing_deg.to_radians(),
            handback_after_ns,
            takeover_obstacle_m: params.takeover_obstacle_m,
        },
        clearance_m: params.clearance_m,
    };
    Ok((config, stick_period))
}

/// A params duration in seconds, in [0, 1 h), as nanoseconds.
fn nanos(field: &str, seconds: f64) -> Result<u64, ParamsError> {
    let hour = Duration::ZERO..Duration::from_secs(3600);
    let duration = seconds_param(field, seconds, hour)?;
    // Under an hour always fits; saturate rather than wrap should the range ever grow.
    Ok(u64::try_from(duration.as_nanos()).unwrap_or(u64::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_pass_and_convert() {
        let (config, period) = config(&Params::default()).unwrap();
        assert_eq!(config.reaction_ns, 250_000_000);
        assert_eq!(period.as_nanos(), 33_333_333);
    }

    #[test]
    fn every_bad_value_names_its_field() {
        type Spoil = fn(&mut Params);
        let spoilt: [(&str, Spoil); 14] = [
            ("rate_hz", |p| p.rate_hz = 1e-30),
            ("rate_hz", |p| p.rate_hz = f64::NAN),
            ("reaction_s", |p| p.reaction_s = 1e20),
            ("handback_s", |p| p.handback_s = -1.0),
            ("gain", |p| p.gain = f32::NAN),
            ("gain", |p| p.gain = 1.5),
            ("bearing_noise_deg", |p| p.bearing_noise_deg = f64::INFINITY),
            ("forward_cone_deg", |p| p.forward_cone_deg = 1e300),
            ("lateral_noise_m", |p| p.lateral_noise_m = -0.1),
            ("takeover_obstacle_m", |p| p.takeover_obstacle_m = f64::NAN),
            ("handback_bearing_deg", |p| p.handback_bearing_deg = 30.0),
            ("takeover_bearing_deg", |p| p.takeover_bearing_deg = 200.0),
            ("clearance_m", |p| p.clearance_m = -0.5),
            ("clearance_m", |p| p.clearance_m = f64::NAN),
        ];
        for (field, spoil) in spoilt {
            let mut p = Params::default();
            spoil(&mut p);
            let error = config(&p).unwrap_err();
            assert_eq!(error.path(), field, "{error}");
        }
    }
}
