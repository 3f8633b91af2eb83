//! The `estop` verbs, and landing when stopped mid-air.

use std::time::Instant;

use hitl_sdk::{
    control::{EstopReply, EstopRequest, RESET_IS_ITS_OWN_VERB},
    Request,
};

use super::Driver;
use crate::{
    control::Phase,
    wire::{self, Action},
};

impl Driver {
    /// Stopped with the vehicle in the air under our control: `NAV_LAND` once, so the vehicle
    /// does not wait for the autopilot's own command-loss failsafe (which may only hold it).
    pub(super) fn land_on_stop(&mut self) {
        let flying = matches!(self.pilot.phase, Phase::TakingOff | Phase::Flying);
        if !self.commands || !flying || !self.telemetry.airborne() {
            return;
        }
        let Some(target) = self.telemetry.target else {
            return;
        };
        let sent = self.link.send(&wire::message(
            Action::Land,
            self.pilot.autopilot(),
            target,
            0,
        ));
        tracing::warn!(
            "stopping with the vehicle at {:.2} m: {}",
            self.telemetry.altitude_m,
            if sent {
                "NAV_LAND sent; the autopilot lands it"
            } else {
                "NAV_LAND could not be sent; the autopilot's own failsafe takes over"
            }
        );
    }

    /// `estop`: land in place; every command is refused until `estop/reset`.
    pub(super) fn estop(&mut self, request: Request, now: Instant) {
        let mut out = std::mem::take(&mut self.actions);
        let entered = self.pilot.estop(now, &self.telemetry, &mut out);
        self.send(&mut out, now);
        self.actions = out;
        let altitude_m = self.telemetry.altitude_m;
        let mut message = if entered {
            let m = format!(
                "landing (NAV_LAND) from {altitude_m:.2} m; every command is ignored until reset"
            );
            tracing::warn!("e-stop: {m}");
            m
        } else {
            format!("already in e-stop (altitude {altitude_m:.2} m)")
        };
        if EstopRequest::asked_reset(&request.payload()) {
            message = format!("{RESET_IS_ITS_OWN_VERB}; {message}");
        }
        self.reply(request, true, message);
    }

    pub(super) fn reset(&mut self, request: Request) {
        let (ok, message) = if !self.pilot.estopped {
            (true, "not in e-stop: nothing to reset".to_owned())
        } else if self.telemetry.airborne() {
            (
                false,
                format!(
                    "refused: still landing from the e-stop ({:.2} m up); reset once it has \
                     landed",
                    self.telemetry.altitude_m
                ),
            )
        } else {
            self.pilot.reset();
            tracing::info!("e-stop reset: the vehicle stays landed until a new command");
            (
                true,
                "e-stop reset: the vehicle stays landed until a new command".to_owned(),
            )
        };
        self.reply(request, ok, message);
    }

    fn reply(&self, request: Request, ok: bool, message: String) {
        request.reply(&EstopReply::vehicle(
            ok,
            &self.name,
            self.pilot.estopped,
            message,
        ));
    }
}
