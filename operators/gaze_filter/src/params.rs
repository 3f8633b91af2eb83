//! The filter's params and their checks: the I-VT thresholds (Tobii's defaults) and the viewing
//! geometry that turns image coordinates into degrees (the thesis's display by default).

use std::time::Duration;

use hitl_sdk::ParamsError;
use schemars::JsonSchema;
use serde::Deserialize;

use crate::{
    ivt::Settings,
    viewing::{Screen, Viewing, Window},
};

#[derive(Debug, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    /// Faster than this (degrees per second) is a saccade; at or below, part of a fixation.
    pub velocity_threshold_deg_s: f64,
    /// A sample's speed is measured across this window around it (milliseconds).
    pub velocity_window_ms: f64,
    /// A fixation goes on across a gap in the samples (a blink, a lost sample) at most this long
    /// (milliseconds), if the eye is where it was before the gap.
    pub max_gap_ms: f64,
    /// Slow samples make a fixation only if they last this long (milliseconds).
    pub min_fixation_ms: f64,
    /// `median`: positions through a moving median of three samples before the speed is
    /// measured (a screen tracker's noise would otherwise read as saccades); `none`: raw.
    pub noise_reduction: NoiseReduction,
    /// The display the image is shown on.
    pub screen: Screen,
    /// Where on the screen the image is shown (screen pixels); absent = the whole screen.
    pub window: Option<Window>,
    /// From the eye to the screen, centimetres.
    pub distance_cm: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            velocity_threshold_deg_s: 30.0,
            velocity_window_ms: 20.0,
            max_gap_ms: 75.0,
            min_fixation_ms: 60.0,
            noise_reduction: NoiseReduction::Median,
            screen: Screen::default(),
            window: None,
            distance_cm: 61.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum NoiseReduction {
    Median,
    None,
}

/// The checked params: the filter's settings and the geometry.
#[derive(Debug, Clone, Copy)]
pub struct Config {
    pub settings: Settings,
    pub viewing: Viewing,
}

/// A finite value in `[min, max]`, or an error naming `path`.
fn within(path: &str, value: f64, min: f64, max: f64, unit: &str) -> Result<f64, ParamsError> {
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(value)
    } else {
        Err(ParamsError::invalid(
            path,
            format!("must be {unit} in [{min}, {max}], got {value}"),
        ))
    }
}

fn millis(path: &str, value: f64, min: f64, max: f64) -> Result<u64, ParamsError> {
    let ms = within(path, value, min, max, "milliseconds")?;
    // In range, so the conversion cannot fail; a failure would still be an error, not a panic.
    Duration::try_from_secs_f64(ms / 1000.0)
        .ok()
        .and_then(|d| u64::try_from(d.as_nanos()).ok())
        .ok_or_else(|| ParamsError::invalid(path, format!("{ms} ms is no duration")))
}

pub fn configure(params: &Params) -> Result<Config, ParamsError> {
    let threshold_deg_s = within(
        "velocity_threshold_deg_s",
        params.velocity_threshold_deg_s,
        1.0,
        1000.0,
        "degrees per second",
    )?;
    let window_ns = millis("velocity_window_ms", params.velocity_window_ms, 1.0, 1000.0)?;
    let max_gap_ns = millis("max_gap_ms", params.max_gap_ms, 0.0, 1000.0)?;
    let min_fixation_ns = millis("min_fixation_ms", params.min_fixation_ms, 0.0, 10_000.0)?;
    let screen = params.screen;
    for (path, px) in [
        ("screen.width_px", screen.width_px),
        ("screen.height_px", screen.height_px),
    ] {
        within(path, f64::from(px), 1.0, 100_000.0, "pixels")?;
    }
    within(
        "screen.diagonal_in",
        screen.diagonal_in,
        1.0,
        1000.0,
        "inches",
    )?;
    let distance_cm = within(
        "distance_cm",
        params.distance_cm,
        5.0,
        10_000.0,
        "centimetres",
    )?;
    if let Some(window) = params.window {
        let (w, h) = (f64::from(screen.width_px), f64::from(screen.height_px));
        within("window.x", window.x, -w, w, "screen pixels")?;
        within("window.y", window.y, -h, h, "screen pixels")?;
        within("window.width", window.width, 1.0, 2.0 * w, "screen pixels")?;
        within(
            "window.height",
            window.height,
            1.0,
            2.0 * h,
            "screen pixels",
        )?;
    }
    Ok(Config {
        settings: Settings {
            threshold_deg_s,
            window_ns,
            max_gap_ns,
            min_fixation_ns,
            median: params.noise_reduction == NoiseReduction::Median,
        },
        viewing: Viewing::new(screen, params.window, distance_cm),
    })
}

#[cfg(test)]
mod tests {
    use hitl_sdk::parse_params;
    use serde_json::json;

    use super::*;

    fn check(params: serde_json::Value) -> Result<Config, ParamsError> {
        configure(&parse_params(&params)?)
    }

    #[test]
    fn every_range_rule_names_its_param() {
        let config = check(json!({})).unwrap();
        assert_eq!(config.settings.delay_ns(), 145_000_000);
        check(json!({ "window": { "x": 0, "y": 0, "width": 1280, "height": 960 } })).unwrap();
        for (params, path) in [
            (
                json!({ "velocity_threshold_deg_s": 0 }),
                "velocity_threshold_deg_s",
            ),
            (json!({ "velocity_window_ms": 0 }), "velocity_window_ms"),
            (json!({ "max_gap_ms": -1 }), "max_gap_ms"),
            (json!({ "min_fixation_ms": 1e20 }), "min_fixation_ms"),
            (json!({ "screen": { "width_px": 0 } }), "screen.width_px"),
            (
                json!({ "screen": { "diagonal_in": 0 } }),
                "screen.diagonal_in",
            ),
            (json!({ "distance_cm": 1 }), "distance_cm"),
            (
                json!({ "window": { "x": 0, "y": 0, "width": 0, "height": 10 } }),
                "window.width",
            ),
        ] {
            let error = check(params.clone()).unwrap_err();
            assert_eq!(error.path(), path, "{params}: {error}");
        }
    }
}
