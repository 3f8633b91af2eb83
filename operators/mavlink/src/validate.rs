//! Every rule of the mavlink operator's params, in one place: [`configure`] runs them for
//! `hitl-flow check` (which reports the field with its file and line) and again before `run`,
//! which gets the [`Config`] it made, so what passes the check is exactly what runs.

use std::{path::Path, time::Duration};

use hitl_sdk::{range_param, rate_param, timeout_param, ParamsError};

use crate::{url::Url, Params};

/// Setpoints faster than this only load the link (PX4 wants ≥ 2 Hz, ArduPilot ≥ 1/3 Hz).
const MAX_SETPOINT_HZ: f64 = 100.0;
/// No autopilot streams its IMU faster over MAVLink.
const MAX_IMU_HZ: f64 = 1_000.0;

/// The params' durations, converted once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Timing {
    pub command_timeout: Duration,
    pub land_timeout: Duration,
    pub command_max_age: Duration,
    pub setpoint_period: Duration,
    pub connect_timeout: Duration,
    pub heartbeat_timeout: Duration,
}

/// What the operator runs with: its params, checked, and what they give.
#[derive(Debug)]
pub struct Config {
    pub(crate) params: Params,
    pub(crate) url: Url,
    pub(crate) timing: Timing,
}

pub(crate) fn configure(params: Params, base: &Path) -> Result<Config, ParamsError> {
    let timing = check(&params)?;
    let url = match Url::parse(&params.url).map_err(|m| ParamsError::invalid("url", m))? {
        Url::File(path) => {
            let path = base.join(path);
            if !path.is_file() {
                return Err(ParamsError::invalid(
                    "url",
                    format!("telemetry log {} does not exist", path.display()),
                ));
            }
            Url::File(path)
        }
        other => other,
    };
    Ok(Config {
        params,
        url,
        timing,
    })
}

fn check(p: &Params) -> Result<Timing, ParamsError> {
    let timing = Timing {
        command_timeout: timeout_param("command_timeout_s", p.command_timeout_s)?,
        land_timeout: timeout_param("land_timeout_s", p.land_timeout_s)?,
        command_max_age: timeout_param("command_max_age_s", p.command_max_age_s)?,
        setpoint_period: rate_param("setpoint_hz", p.setpoint_hz, MAX_SETPOINT_HZ)?,
        connect_timeout: timeout_param("connect_timeout_s", p.connect_timeout_s)?,
        heartbeat_timeout: timeout_param("heartbeat_timeout_s", p.heartbeat_timeout_s)?,
    };
    // The rate asked of the autopilot: checked here, sent as an interval in `run`.
    rate_param("imu_hz", p.imu_hz, MAX_IMU_HZ)?;
    if timing.land_timeout <= timing.command_timeout {
        return Err(ParamsError::invalid(
            "land_timeout_s",
            "must be longer than command_timeout_s (hover first, then land)".into(),
        ));
    }
    // The hover must come before the autopilot's own failsafe would: a setpoint period at most
    // a third of the command timeout keeps the stream steady.
    if timing.setpoint_period * 2 > timing.command_timeout {
        return Err(ParamsError::invalid(
            "setpoint_hz",
            format!(
                "must give at least two setpoints within command_timeout_s ({} s)",
                p.command_timeout_s
            ),
        ));
    }
    range_param("takeoff_alt_m", p.takeoff_alt_m, 0.5..=100.0)?;
    range_param("limits.horizontal_m_s", p.limits.horizontal_m_s, 0.0..=20.0)?;
    range_param("limits.vertical_m_s", p.limits.vertical_m_s, 0.0..=10.0)?;
    range_param("limits.yaw_rate_rad_s", p.limits.yaw_rate_rad_s, 0.0..=6.0)?;
    Ok(timing)
}

/// A params duration in seconds: positive, under a day.
#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use serde_json::json;

    use super::*;

    fn params(extra: serde_json::Value) -> Params {
        let mut value = json!({ "url": "udpin:0.0.0.0:14550" });
        if let (Some(map), Some(extra)) = (value.as_object_mut(), extra.as_object()) {
            map.extend(extra.clone());
        }
        hitl_sdk::parse_params(&value).unwrap()
    }

    #[test]
    fn the_defaults_pass() {
        let config = configure(params(json!({})), Path::new(".")).unwrap();
        assert_eq!(config.timing.setpoint_period, Duration::from_millis(50));
        assert_eq!(config.url, Url::UdpIn("0.0.0.0:14550".into()));
        assert!(!config.params.allow_arm);
        assert!(config.params.commands);
    }

    #[test]
    fn every_bad_value_names_its_field() {
        for (field, bad) in [
            ("url", json!("udp:1.2.3.4:5")),
            ("url", json!("file:/nonexistent/flight.tlog")),
            ("setpoint_hz", json!(0.0)),
            ("setpoint_hz", json!(1e9)),
            ("setpoint_hz", json!(2.0)),
            ("imu_hz", json!(-1.0)),
            ("command_timeout_s", json!(-1.0)),
            ("land_timeout_s", json!(0.2)),
            ("command_max_age_s", json!(1e20)),
            ("connect_timeout_s", json!(0.0)),
            ("heartbeat_timeout_s", json!(1e300)),
            ("takeoff_alt_m", json!(0.0)),
            ("takeoff_alt_m", json!(1e6)),
        ] {
            let error = configure(params(json!({ field: bad })), Path::new(".")).unwrap_err();
            assert_eq!(error.path(), field, "{bad}: {error}");
        }
        for (field, bad) in [
            ("horizontal_m_s", json!(-1.0)),
            ("vertical_m_s", json!(100.0)),
            ("yaw_rate_rad_s", json!(7.0)),
        ] {
            let error =
                configure(params(json!({ "limits": { field: bad } })), Path::new(".")).unwrap_err();
            assert_eq!(error.path(), format!("limits.{field}"), "{bad}: {error}");
        }
    }

    #[test]
    fn unknown_autopilots_and_params_are_refused() {
        let value = json!({ "url": "udpin:0.0.0.0:1", "autopilot": "betaflight" });
        assert!(hitl_sdk::parse_params::<Params>(&value).is_err());
        let value = json!({ "url": "udpin:0.0.0.0:1", "alow_arm": true });
        assert!(hitl_sdk::parse_params::<Params>(&value).is_err());
    }
}
