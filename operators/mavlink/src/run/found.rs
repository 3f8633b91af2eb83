//! The vehicle found (its first heartbeat, or its heartbeat back): which autopilot, the streams
//! asked of it, and its own command-loss timeout, read before any takeoff.

use std::time::{Duration, Instant};

use super::Driver;
use crate::{modes::Autopilot, url::Url, wire};

/// Message ids asked for once the vehicle is found, with their rate (Hz; `None`: `imu_hz`,
/// `Some(0.0)`: the setpoint rate).
const STREAMS: [(u32, &str, Option<f64>); 6] = [
    (0, "HEARTBEAT", Some(4.0)),
    (1, "SYS_STATUS", Some(2.0)),
    (30, "ATTITUDE", Some(0.0)),
    (32, "LOCAL_POSITION_NED", Some(0.0)),
    (105, "HIGHRES_IMU", None),
    (245, "EXTENDED_SYS_STATE", Some(4.0)),
];
pub(super) const PARAM_RETRY: Duration = Duration::from_secs(1);

impl Driver {
    /// The vehicle's first heartbeat: which autopilot, then its streams and its failsafe.
    pub(super) fn found(&mut self, now: Instant) {
        let t = &self.telemetry;
        let Some(target) = t.target else { return };
        let configured = self.pilot.autopilot();
        let autopilot = match (configured, t.seen_autopilot) {
            (Autopilot::Auto, Some(seen)) => seen,
            (Autopilot::Auto, None) => Autopilot::Auto,
            (configured, seen) => {
                if seen.is_some_and(|s| s != configured) {
                    tracing::warn!(
                        "autopilot: {} is configured but the vehicle says it is {}; \
                         flying it as {}",
                        configured.name(),
                        seen.map_or("unknown", Autopilot::name),
                        configured.name()
                    );
                }
                configured
            }
        };
        self.pilot.set_autopilot(autopilot);
        self.alive = true;
        tracing::info!(
            "found {} system {} component {} ({}, {}) after {:.1} s",
            if autopilot == Autopilot::Auto {
                "an unknown autopilot,"
            } else {
                autopilot.name()
            },
            target.system,
            target.component,
            autopilot.mode_name(t.custom_mode),
            if t.armed { "armed" } else { "disarmed" },
            now.saturating_duration_since(self.started).as_secs_f64()
        );
        if autopilot == Autopilot::Auto && self.commands {
            tracing::warn!(
                "the vehicle is neither PX4 nor ArduPilot: commands are refused (set \
                 `autopilot:` to fly it as one); telemetry still flows"
            );
        }
        if matches!(self.url, Url::File(_)) {
            return;
        }
        self.streams_asked = Some(now);
        for (id, name, hz) in STREAMS {
            let hz = match hz {
                None => self.imu_hz,
                Some(0.0) => self.setpoint_hz,
                Some(hz) => hz,
            };
            tracing::debug!("asking for {name} at {hz} Hz");
            self.link
                .send(&wire::message_interval(target, id, (1e6 / hz) as f32));
        }
        self.ask_param(now);
    }

    pub(super) fn ask_param(&mut self, now: Instant) {
        let Some(target) = self.telemetry.target else {
            return;
        };
        if !self.commands || self.pilot.autopilot() == Autopilot::Auto {
            return;
        }
        self.param_asked = Some(now);
        let name = self.pilot.autopilot().loss_timeout_param();
        self.link.send(&wire::param_read(target, name));
    }

    pub(super) fn param(&mut self, name: &str, value: f32) {
        let wanted = self.pilot.autopilot().loss_timeout_param();
        if name != wanted || self.failsafe_param == Some(value) {
            return;
        }
        self.failsafe_param = Some(value);
        if value > 0.0 {
            tracing::info!("{name} = {value} s: the autopilot's own failsafe if setpoints stop");
            self.pilot.failsafe_ok = true;
        } else {
            tracing::error!(
                "{name} = {value}: the autopilot has no command-loss failsafe of its own; \
                 takeoff is refused (set {name} > 0 on the autopilot)"
            );
            self.pilot.failsafe_ok = false;
        }
    }
}
