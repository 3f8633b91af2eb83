//! The pilot: what to ask of the drone, from the flow's commands, the time since the last one
//! and what the drone says. Pure (no I/O; time and the drone's report are inputs), so every rule
//! is tested here: it never takes off unless allowed, flies velocity commands only in the air,
//! hovers then lands when commands stop, lands on `Kill`, and once in e-stop only lands until a
//! reset on the ground.

use std::time::{Duration, Instant};

use hitl_schemas::{FlightMode, VehicleCommand, Velocity};

use crate::{
    velocity::{Percent, VelocityLoop},
    Limits,
};

/// A one-shot action the drone has not taken up yet is sent again this often.
const RESEND: Duration = Duration::from_secs(1);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// On the ground, or nothing asked yet.
    Idle,
    TakingOff,
    Flying,
    Landing,
}

/// The watchdog's stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hold {
    None,
    Hover,
    Land,
}

/// Olympe's one-shot piloting commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    TakeOff,
    Land,
}

/// The drone's `FlyingStateChanged`, as far as the pilot cares.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FlyingState {
    #[default]
    Landed,
    TakingOff,
    Hovering,
    Flying,
    Landing,
    /// Motors cut or ramping, an emergency landing: the drone's own business.
    Other,
}

impl FlyingState {
    pub fn airborne(self) -> bool {
        matches!(
            self,
            FlyingState::TakingOff
                | FlyingState::Hovering
                | FlyingState::Flying
                | FlyingState::Landing
        )
    }
}

/// What the drone last reported.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Seen {
    pub flying: FlyingState,
    /// Its speed in the body frame (FLU), once it has said.
    pub velocity_body_m_s: Option<[f64; 3]>,
}

#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub allow_takeoff: bool,
    pub limits: Limits,
    pub command_timeout: Duration,
    pub land_timeout: Duration,
    pub velocity: VelocityLoop,
}

/// Why a command was not acted on (each logged by the caller).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    NonFinite(&'static str),
    EStopped,
    /// `TakingOff` with `allow_takeoff: false`.
    TakeoffNotAllowed,
    /// A velocity or hover command with the drone on the ground: take off first.
    NotAirborne,
}

/// What one tick asks of the drone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    pub percent: Percent,
    pub action: Option<Action>,
    /// The watchdog's stage changed to this.
    pub hold_changed: Option<Hold>,
    /// The drone came down after a landing this driver asked for.
    pub landed: bool,
}

#[derive(Debug)]
pub struct Pilot {
    s: Settings,
    pub phase: Phase,
    pub estopped: bool,
    velocity: Velocity,
    last_command: Option<Instant>,
    sent: Option<(Action, Instant)>,
    hold: Hold,
}

impl Pilot {
    pub fn new(s: Settings) -> Pilot {
        Pilot {
            s,
            phase: Phase::Idle,
            estopped: false,
            velocity: Velocity::default(),
            last_command: None,
            sent: None,
            hold: Hold::None,
        }
    }

    pub fn hold(&self) -> Hold {
        self.hold
    }

    /// A fresh command from the flow; a one-shot action to send at once, if any.
    pub fn command(
        &mut self,
        c: &VehicleCommand,
        now: Instant,
        seen: &Seen,
    ) -> Result<Option<Action>, Refusal> {
        let v = c.velocity;
        for (name, x) in [
            ("velocity.vx_m_s", v.vx_m_s),
            ("velocity.vy_m_s", v.vy_m_s),
            ("velocity.vz_m_s", v.vz_m_s),
            ("velocity.yaw_rate_rad_s", v.yaw_rate_rad_s),
        ] {
            if !x.is_finite() {
                return Err(Refusal::NonFinite(name));
            }
        }
        if self.estopped {
            return Err(Refusal::EStopped);
        }
        let airborne = seen.flying.airborne();
        let action = match c.mode {
            FlightMode::Landing | FlightMode::Kill => {
                self.last_command = Some(now);
                self.land(now, seen)
            }
            FlightMode::Landed => {
                self.last_command = Some(now);
                if airborne && self.phase != Phase::Idle {
                    self.land(now, seen)
                } else {
                    if !airborne {
                        self.phase = Phase::Idle;
                    }
                    None
                }
            }
            FlightMode::TakingOff => {
                if !self.s.allow_takeoff {
                    return Err(Refusal::TakeoffNotAllowed);
                }
                self.last_command = Some(now);
                self.velocity = Velocity::default();
                if airborne {
                    // Up already (by its controller, or a takeoff before): flown from here.
                    self.phase = Phase::Flying;
                    None
                } else {
                    self.phase = Phase::TakingOff;
                    self.once(Action::TakeOff, now)
                }
            }
            FlightMode::Velocity | FlightMode::Hover => {
                if !airborne || self.phase == Phase::Landing && seen.flying == FlyingState::Landing
                {
                    return Err(Refusal::NotAirborne);
                }
                self.last_command = Some(now);
                self.phase = Phase::Flying;
                self.velocity = if c.mode == FlightMode::Hover {
                    Velocity::default()
                } else {
                    let l = &self.s.limits;
                    v.limited(l.horizontal_m_s, l.vertical_m_s, l.yaw_rate_rad_s)
                };
                None
            }
        };
        Ok(action)
    }

    /// E-stop: land in place; every command is refused until [`Pilot::reset`]. Whether it was
    /// entered now, and the action to send.
    pub fn estop(&mut self, now: Instant, seen: &Seen) -> (bool, Option<Action>) {
        let entered = !self.estopped;
        self.estopped = true;
        // Sent again even if sent a moment ago: an e-stop is never rate-limited.
        self.sent = None;
        (entered, self.land(now, seen))
    }

    /// Leaves the e-stop: only on the ground.
    pub fn reset(&mut self, seen: &Seen) -> bool {
        if seen.flying.airborne() {
            return false;
        }
        self.estopped = false;
        self.phase = Phase::Idle;
        self.last_command = None;
        self.hold = Hold::None;
        true
    }

    fn land(&mut self, now: Instant, seen: &Seen) -> Option<Action> {
        self.phase = Phase::Landing;
        self.velocity = Velocity::default();
        if seen.flying.airborne() && seen.flying != FlyingState::Landing {
            self.once(Action::Land, now)
        } else {
            None
        }
    }

    /// `action` unless it went less than [`RESEND`] ago.
    fn once(&mut self, action: Action, now: Instant) -> Option<Action> {
        if let Some((last, at)) = self.sent {
            if last == action && now.saturating_duration_since(at) < RESEND {
                return None;
            }
        }
        self.sent = Some((action, now));
        Some(action)
    }

    /// Each tick: the watchdog, the phase's progress, and the piloting percentages.
    pub fn tick(&mut self, now: Instant, seen: &Seen) -> Tick {
        let mut action = None;
        let mut landed = false;
        match self.phase {
            Phase::TakingOff
                if matches!(seen.flying, FlyingState::Hovering | FlyingState::Flying) =>
            {
                self.phase = Phase::Flying;
            }
            Phase::TakingOff if !seen.flying.airborne() => {
                action = self.once(Action::TakeOff, now);
            }
            Phase::Landing if !seen.flying.airborne() => {
                self.phase = Phase::Idle;
                landed = true;
            }
            Phase::Landing => action = self.land(now, seen),
            _ => {}
        }
        let quiet = self
            .last_command
            .map(|last| now.saturating_duration_since(last));
        let hold = match (quiet, self.phase) {
            (Some(q), Phase::TakingOff | Phase::Flying) if q >= self.s.land_timeout => Hold::Land,
            (Some(q), Phase::TakingOff | Phase::Flying) if q >= self.s.command_timeout => {
                Hold::Hover
            }
            (_, Phase::Landing) if self.hold == Hold::Land => Hold::Land,
            _ => Hold::None,
        };
        let hold_changed = (hold != self.hold).then_some(hold);
        self.hold = hold;
        if hold == Hold::Land && self.phase != Phase::Landing {
            action = self.land(now, seen);
        }
        let percent = if self.phase == Phase::Flying && hold == Hold::None && !self.estopped {
            self.s
                .velocity
                .percent(&self.velocity, seen.velocity_body_m_s)
        } else {
            Percent::default()
        };
        Tick {
            percent,
            action,
            hold_changed,
            landed,
        }
    }
}

#[cfg(test)]
mod tests;
