//! The sim's params beyond their shape: rates, timeouts and the camera must be positive and
//! finite, and every duration derived from them is made fallibly, so a bad value is a params
//! error naming the field — never a panic.

use std::time::Duration;

use hitl_runtime::{
    sdk::{rate_param, seconds_param, ParamsError},
    NodeError,
};

use crate::Params;

pub(crate) fn bad(field: &str) -> NodeError {
    invalid(field, "must be a positive number".into())
}

fn invalid(field: &str, message: String) -> NodeError {
    NodeError::Params(ParamsError::Invalid {
        path: field.into(),
        message,
    })
}

/// A params duration in seconds (positive, under a day), or a params error naming the field.
pub(crate) fn seconds(field: &str, secs: f64) -> Result<Duration, NodeError> {
    let day = Duration::from_nanos(1)..Duration::from_secs(86_400);
    Ok(seconds_param(field, secs, day)?)
}

/// The period of a params rate in Hz (at most 10 kHz), or a params error naming the field.
pub(crate) fn period(field: &str, hz: f64) -> Result<Duration, NodeError> {
    Ok(rate_param(field, hz, 10_000.0)?)
}

pub(crate) fn check(params: &Params) -> Result<(), NodeError> {
    let c = &params.camera;
    let positive = [
        ("physics_hz", params.physics_hz),
        ("imu_hz", params.imu_hz),
        ("state_hz", params.state_hz),
        ("command_timeout_s", params.command_timeout_s),
        ("land_timeout_s", params.land_timeout_s),
        ("stop_land_timeout_s", params.stop_land_timeout_s),
        ("camera.rate_hz", c.rate_hz),
        ("camera.fx", c.fx),
        ("camera.fy", c.fy),
        ("camera.width", f64::from(c.width)),
        ("camera.height", f64::from(c.height)),
    ];
    for (field, value) in positive {
        if !(value > 0.0 && value.is_finite()) {
            return Err(bad(field));
        }
    }
    if params.land_timeout_s <= params.command_timeout_s {
        return Err(invalid(
            "land_timeout_s",
            "must be longer than command_timeout_s (hover first, then land)".into(),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_durations_are_checked_not_panicked_on() {
        assert_eq!(seconds("t", 0.25).unwrap(), Duration::from_millis(250));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY, 1e300] {
            let error = seconds("land_timeout_s", bad).unwrap_err().to_string();
            assert!(error.contains("land_timeout_s"), "{error}");
        }
        assert_eq!(period("hz", 200.0).unwrap(), Duration::from_millis(5));
        for bad in [0.0, -5.0, f64::NAN, f64::INFINITY, 1e-300] {
            let error = period("physics_hz", bad).unwrap_err().to_string();
            assert!(error.contains("physics_hz"), "{error}");
        }
    }
}
