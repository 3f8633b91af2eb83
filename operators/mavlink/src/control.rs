//! The pilot: what to ask of the autopilot, from the flow's commands, the time since the last
//! one and what the vehicle says. Pure (no I/O; time and telemetry are inputs), so every rule
//! is tested here: it never arms unless allowed, takes off the way each autopilot wants, turns
//! velocity commands into setpoints within the limits, hovers then lands when commands stop,
//! and once in e-stop only lands until reset.

use std::time::{Duration, Instant};

use hitl_schemas::{FlightMode, VehicleCommand, Velocity};

use crate::{
    modes::{Autopilot, Mode},
    telemetry::Telemetry,
    wire::Action,
    Limits,
};

/// A one-shot command not yet taken up (no mode change, not armed…) is sent again this often.
const RESEND: Duration = Duration::from_secs(1);
/// PX4 enters OFFBOARD only with setpoints already streaming (≥ 1 s of them, here).
const PX4_SETPOINTS_BEFORE_OFFBOARD: Duration = Duration::from_secs(1);
/// Altitude reached, as a share of `takeoff_alt_m`.
const TAKEN_OFF: f64 = 0.95;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Not under our control: on the ground, or flown by someone else.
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

#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub autopilot: Autopilot,
    pub allow_arm: bool,
    pub allow_terminate: bool,
    pub takeoff_alt_m: f64,
    pub limits: Limits,
    pub command_timeout: Duration,
    pub land_timeout: Duration,
}

/// Why a command was not acted on (each logged by the caller).
#[derive(Debug, Clone, PartialEq)]
pub enum Refusal {
    NonFinite(&'static str),
    EStopped,
    /// The autopilot's own command-loss failsafe is off (its timeout parameter is 0) or unread.
    NoAutopilotFailsafe,
    /// A velocity or hover command with the vehicle on the ground: take off first.
    NotAirborne,
}

/// What a tick has to say (logged by the caller, once per change).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Note {
    /// Taking off, the vehicle is disarmed and `allow_arm` is false (once per attempt).
    ArmRefused,
    /// The watchdog's stage changed.
    Hold(Hold),
    /// The autopilot left GUIDED/OFFBOARD for this `custom_mode` (a pilot on the RC link, a
    /// ground station, its own failsafe): this driver lets go of the vehicle.
    LetGo(u32),
}

#[derive(Debug)]
pub struct Pilot {
    s: Settings,
    pub phase: Phase,
    pub estopped: bool,
    /// The autopilot's command-loss timeout is known and not 0: commands may fly it.
    pub failsafe_ok: bool,
    velocity: Velocity,
    last_command: Option<Instant>,
    /// When each one-shot action was last sent.
    sent: Vec<(Action, Instant)>,
    setpoints_since: Option<Instant>,
    takeoff_sent: bool,
    hold: Hold,
    arm_refused: bool,
    /// The vehicle was seen in GUIDED/OFFBOARD during this takeoff or flight.
    guided_seen: bool,
}

impl Pilot {
    pub fn new(s: Settings) -> Pilot {
        Pilot {
            s,
            phase: Phase::Idle,
            estopped: false,
            failsafe_ok: false,
            velocity: Velocity::default(),
            last_command: None,
            sent: Vec::new(),
            setpoints_since: None,
            takeoff_sent: false,
            hold: Hold::None,
            arm_refused: false,
            guided_seen: false,
        }
    }

    pub fn autopilot(&self) -> Autopilot {
        self.s.autopilot
    }

    pub fn set_autopilot(&mut self, autopilot: Autopilot) {
        self.s.autopilot = autopilot;
    }

    pub fn hold(&self) -> Hold {
        self.hold
    }

    /// A fresh command from the flow; what to send at once.
    pub fn command(
        &mut self,
        c: &VehicleCommand,
        now: Instant,
        t: &Telemetry,
        out: &mut Vec<Action>,
    ) -> Result<(), Refusal> {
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
        match c.mode {
            FlightMode::Landing => {
                self.fed(now);
                self.land(now, t, out);
            }
            FlightMode::Kill => {
                self.fed(now);
                if self.s.allow_terminate {
                    out.push(Action::Terminate);
                    self.phase = Phase::Landing;
                } else {
                    self.land(now, t, out);
                }
            }
            FlightMode::Landed => {
                self.fed(now);
                if t.airborne() && self.phase != Phase::Idle {
                    self.land(now, t, out);
                } else if !t.airborne() {
                    self.phase = Phase::Idle;
                }
            }
            FlightMode::TakingOff => {
                if !self.failsafe_ok {
                    return Err(Refusal::NoAutopilotFailsafe);
                }
                self.fed(now);
                if matches!(self.phase, Phase::Idle | Phase::Landing) && !t.airborne() {
                    self.phase = Phase::TakingOff;
                    self.takeoff_sent = false;
                    self.arm_refused = false;
                    self.guided_seen = false;
                    self.setpoints_since = None;
                    self.sent.clear();
                }
                // The takeoff's steps go out on the setpoint timer.
                let _ = out;
            }
            FlightMode::Velocity | FlightMode::Hover => {
                if !matches!(self.phase, Phase::TakingOff | Phase::Flying) || !t.airborne() {
                    return Err(Refusal::NotAirborne);
                }
                self.fed(now);
                self.phase = Phase::Flying;
                self.velocity = if c.mode == FlightMode::Hover {
                    Velocity::default()
                } else {
                    clamp(v, &self.s.limits)
                };
                out.push(Action::Setpoint(self.velocity));
            }
        }
        Ok(())
    }

    fn fed(&mut self, now: Instant) {
        self.last_command = Some(now);
    }

    /// E-stop: land in place; every command is refused until [`Pilot::reset`].
    pub fn estop(&mut self, now: Instant, t: &Telemetry, out: &mut Vec<Action>) -> bool {
        let entered = !self.estopped;
        self.estopped = true;
        self.land(now, t, out);
        entered
    }

    pub fn reset(&mut self) {
        self.estopped = false;
        self.phase = Phase::Idle;
        self.last_command = None;
    }

    fn land(&mut self, now: Instant, t: &Telemetry, out: &mut Vec<Action>) {
        self.phase = Phase::Landing;
        self.velocity = Velocity::default();
        if t.airborne() && !self.s.autopilot.is(t.custom_mode, Mode::Land) {
            self.once(Action::Land, now, out);
        }
    }

    /// Sends `action` unless it went less than [`RESEND`] ago.
    fn once(&mut self, action: Action, now: Instant, out: &mut Vec<Action>) {
        if let Some((_, at)) = self.sent.iter_mut().find(|(a, _)| *a == action) {
            if now.saturating_duration_since(*at) < RESEND {
                return;
            }
            *at = now;
        } else {
            self.sent.push((action, now));
        }
        out.push(action);
    }

    /// Each setpoint period: the watchdog, and what the phase keeps sending.
    pub fn tick(&mut self, now: Instant, t: &Telemetry, out: &mut Vec<Action>) -> Option<Note> {
        if let Some(note) = self.someone_else(t) {
            return Some(note);
        }
        let mut note = None;
        let quiet = self
            .last_command
            .map(|last| now.saturating_duration_since(last));
        let hold = match (quiet, self.phase) {
            (Some(q), _) if q >= self.s.land_timeout && self.phase != Phase::Idle => Hold::Land,
            (Some(q), Phase::TakingOff | Phase::Flying) if q >= self.s.command_timeout => {
                Hold::Hover
            }
            _ => Hold::None,
        };
        if hold != self.hold && !self.estopped {
            note = Some(Note::Hold(hold));
        }
        self.hold = hold;
        match self.phase {
            Phase::Idle => {}
            Phase::Landing => self.land(now, t, out),
            _ if hold == Hold::Land => self.land(now, t, out),
            Phase::Flying => {
                let v = if hold == Hold::Hover {
                    Velocity::default()
                } else {
                    self.velocity
                };
                out.push(Action::Setpoint(v));
            }
            Phase::TakingOff => {
                if self.take_off(now, t, out) {
                    note = note.or(Some(Note::ArmRefused));
                }
            }
        }
        note
    }

    /// Once the vehicle was in GUIDED/OFFBOARD for us, another mode means someone else took it:
    /// LAND is followed (no more setpoints), any other mode lets go (never fought over).
    fn someone_else(&mut self, t: &Telemetry) -> Option<Note> {
        if !matches!(self.phase, Phase::TakingOff | Phase::Flying) || self.estopped {
            return None;
        }
        let ap = self.s.autopilot;
        if ap.is(t.custom_mode, Mode::Guided) {
            self.guided_seen = true;
            return None;
        }
        if !self.guided_seen {
            return None;
        }
        self.guided_seen = false;
        if ap.is(t.custom_mode, Mode::Land) {
            self.phase = Phase::Landing;
            return None;
        }
        self.phase = Phase::Idle;
        self.hold = Hold::None;
        Some(Note::LetGo(t.custom_mode))
    }

    /// One step of the takeoff; true when arming is refused (the first time this attempt).
    fn take_off(&mut self, now: Instant, t: &Telemetry, out: &mut Vec<Action>) -> bool {
        let ap = self.s.autopilot;
        let guided = ap.is(t.custom_mode, Mode::Guided);
        if ap == Autopilot::Px4 {
            // Setpoints first (a climb once armed and in OFFBOARD, else zero), then OFFBOARD.
            let since = *self.setpoints_since.get_or_insert(now);
            let climbing = guided && t.armed && t.altitude_m < TAKEN_OFF * self.s.takeoff_alt_m;
            let vz = if climbing {
                self.s.limits.vertical_m_s.min(1.0)
            } else {
                0.0
            };
            out.push(Action::Setpoint(Velocity {
                vz_m_s: vz,
                ..Velocity::default()
            }));
            if now.saturating_duration_since(since) < PX4_SETPOINTS_BEFORE_OFFBOARD {
                return false;
            }
            if !guided {
                self.once(Action::SetMode(Mode::Guided), now, out);
                return false;
            }
            if !t.armed {
                return self.arm(now, out);
            }
            self.takeoff_sent = true;
            return false;
        }
        // ArduPilot: GUIDED, armed, then NAV_TAKEOFF.
        if !guided {
            self.once(Action::SetMode(Mode::Guided), now, out);
        } else if !t.armed {
            return self.arm(now, out);
        } else if !self.takeoff_sent {
            self.takeoff_sent = true;
            out.push(Action::Takeoff {
                altitude_m: self.s.takeoff_alt_m as f32,
            });
        }
        false
    }

    fn arm(&mut self, now: Instant, out: &mut Vec<Action>) -> bool {
        if self.s.allow_arm {
            self.once(Action::Arm, now, out);
            return false;
        }
        let first = !self.arm_refused;
        self.arm_refused = true;
        first
    }
}

/// A velocity within the limits: the horizontal speed scaled down to its limit (the direction
/// kept), the vertical speed and the yaw rate clamped.
pub fn clamp(v: Velocity, limits: &Limits) -> Velocity {
    v.limited(
        limits.horizontal_m_s,
        limits.vertical_m_s,
        limits.yaw_rate_rad_s,
    )
}

#[cfg(test)]
mod tests;
