//! Every rule of the anafi operator's params, in one place: [`configure`] runs them for
//! `hitl-flow check` (which reports the field with its file and line) and again before `run`,
//! which gets the [`Config`] it made, so what passes the check is exactly what runs.

use std::{net::IpAddr, path::Path, time::Duration};

use hitl_sdk::{range_param, rate_param, timeout_param, ParamsError};

use crate::Params;

/// Olympe sends its piloting commands at 40 Hz: faster updates only queue.
const MAX_TICK_HZ: f64 = 40.0;

/// The params' durations, converted once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Timing {
    pub command_timeout: Duration,
    pub land_timeout: Duration,
    pub command_max_age: Duration,
    pub tick_period: Duration,
    pub connect_timeout: Duration,
}

/// What the operator runs with: its params, checked, and what they give.
#[derive(Debug)]
pub struct Config {
    pub(crate) params: Params,
    pub(crate) ip: IpAddr,
    pub(crate) timing: Timing,
}

pub(crate) fn configure(mut params: Params, base: &Path) -> Result<Config, ParamsError> {
    let timing = check(&params)?;
    let ip = params.ip.parse::<IpAddr>().map_err(|_| {
        ParamsError::invalid(
            "ip",
            format!(
                "{:?} is no IP address (the Anafi's own Wi-Fi: 192.168.42.1)",
                params.ip
            ),
        )
    })?;
    params.python = base.join(&params.python);
    if !params.python.is_file() {
        return Err(ParamsError::invalid(
            "python",
            format!(
                "no interpreter at {}: make the environment with `scripts/setup --with anafi`",
                params.python.display()
            ),
        ));
    }
    Ok(Config { params, ip, timing })
}

fn check(p: &Params) -> Result<Timing, ParamsError> {
    let timing = Timing {
        command_timeout: timeout_param("command_timeout_s", p.command_timeout_s)?,
        land_timeout: timeout_param("land_timeout_s", p.land_timeout_s)?,
        command_max_age: timeout_param("command_max_age_s", p.command_max_age_s)?,
        tick_period: rate_param("tick_hz", p.tick_hz, MAX_TICK_HZ)?,
        connect_timeout: timeout_param("connect_timeout_s", p.connect_timeout_s)?,
    };
    if timing.land_timeout <= timing.command_timeout {
        return Err(ParamsError::invalid(
            "land_timeout_s",
            "must be longer than command_timeout_s (hover first, then land)".into(),
        ));
    }
    // Olympe stops piloting `command_timeout_s` after the last update: two updates must fit.
    if timing.tick_period * 2 > timing.command_timeout {
        return Err(ParamsError::invalid(
            "tick_hz",
            format!(
                "must give at least two updates within command_timeout_s ({} s)",
                p.command_timeout_s
            ),
        ));
    }
    let d = &p.drone;
    range_param("drone.max_tilt_deg", d.max_tilt_deg, 1.0..=40.0)?;
    range_param(
        "drone.max_vertical_speed_m_s",
        d.max_vertical_speed_m_s,
        0.1..=4.0,
    )?;
    range_param(
        "drone.max_rotation_speed_deg_s",
        d.max_rotation_speed_deg_s,
        3.0..=200.0,
    )?;
    range_param("limits.horizontal_m_s", p.limits.horizontal_m_s, 0.0..=15.0)?;
    range_param(
        "limits.vertical_m_s",
        p.limits.vertical_m_s,
        0.0..=d.max_vertical_speed_m_s,
    )?;
    range_param(
        "limits.yaw_rate_rad_s",
        p.limits.yaw_rate_rad_s,
        0.0..=d.max_rotation_speed_deg_s.to_radians(),
    )?;
    range_param("gains.kp_per_s", p.gains.kp_per_s, 0.0..=20.0)?;
    range_param("gains.drag_per_s", p.gains.drag_per_s, 0.0..=5.0)?;
    Ok(timing)
}

/// A params duration in seconds: positive, under a day.
#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use serde_json::json;

    use super::*;

    /// The test binary stands in for the interpreter: `python` must name a file.
    fn params(extra: serde_json::Value) -> Params {
        let exe = std::env::current_exe().unwrap();
        let mut value = json!({ "python": exe });
        if let (Some(map), Some(extra)) = (value.as_object_mut(), extra.as_object()) {
            map.extend(extra.clone());
        }
        hitl_sdk::parse_params(&value).unwrap()
    }

    #[test]
    fn the_defaults_pass() {
        let config = configure(params(json!({})), Path::new(".")).unwrap();
        assert_eq!(config.timing.tick_period, Duration::from_millis(50));
        assert_eq!(config.ip.to_string(), "192.168.42.1");
        assert!(!config.params.allow_takeoff);
        assert!(config.params.video);
    }

    #[test]
    fn every_bad_value_names_its_field() {
        for (field, bad) in [
            ("ip", json!("anafi.local")),
            ("python", json!("/nonexistent/bin/python")),
            ("tick_hz", json!(0.0)),
            ("tick_hz", json!(100.0)),
            ("tick_hz", json!(2.0)),
            ("command_timeout_s", json!(-1.0)),
            ("land_timeout_s", json!(0.2)),
            ("command_max_age_s", json!(1e20)),
            ("connect_timeout_s", json!(0.0)),
        ] {
            let error = configure(params(json!({ field: bad })), Path::new(".")).unwrap_err();
            assert_eq!(error.path(), field, "{bad}: {error}");
        }
        for (group, field, bad) in [
            ("limits", "horizontal_m_s", json!(-1.0)),
            ("limits", "vertical_m_s", json!(2.0)),
            ("limits", "yaw_rate_rad_s", json!(2.0)),
            ("drone", "max_tilt_deg", json!(45.0)),
            ("drone", "max_vertical_speed_m_s", json!(0.0)),
            ("drone", "max_rotation_speed_deg_s", json!(1.0)),
            ("gains", "kp_per_s", json!(-1.0)),
        ] {
            let error =
                configure(params(json!({ group: { field: bad } })), Path::new(".")).unwrap_err();
            assert_eq!(error.path(), format!("{group}.{field}"), "{bad}: {error}");
        }
    }

    #[test]
    fn unknown_params_are_refused() {
        let value = json!({ "python": "p", "allow_takeof": true });
        assert!(hitl_sdk::parse_params::<Params>(&value).is_err());
    }
}
