//! What reaches the vehicle model: the latest valid command, clamped to the vehicle's limits,
//! held by the watchdog when commands stop, and overridden by the e-stop. Pure: the caller
//! passes the time, so every rule is testable without a clock.
//!
//! - A command with a non-finite component is refused (the caller counts it); it counts as no
//!   command, so the previous one ages and the watchdog applies. Any finite command is clamped
//!   to the vehicle's limits, 1e300 included.
//! - E-stop: land in place and ignore every command until reset. After the reset the vehicle
//!   keeps landing (or stays landed) until a command *received after the reset* arrives — the
//!   command in force before the e-stop is never resumed.

use std::time::Instant;

use hitl_schemas::{ControlSource, FlightMode, VehicleCommand};
use nalgebra::Vector3;

use crate::{
    vehicle::{finite_limit, Setpoint},
    watchdog::{Hold, Watchdog},
    world::VehicleLimits,
};

/// What the vehicle is to do now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Control {
    /// A fresh command (finite, clamped).
    Execute(Setpoint),
    /// No command yet this episode, or the watchdog's first stage.
    Hover,
    /// The watchdog's second stage.
    Land,
    /// E-stopped, or reset with no command since: land in place, stay landed.
    Stopped,
}

impl Control {
    pub fn setpoint(self) -> Setpoint {
        match self {
            Control::Execute(setpoint) => setpoint,
            Control::Hover => Setpoint::HOVER,
            Control::Land | Control::Stopped => Setpoint {
                mode: FlightMode::Landing,
                ..Setpoint::HOVER
            },
        }
    }
}

/// What became of one command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accepted {
    Yes,
    /// A NaN or infinite component (the first such, named as in the message): refused.
    NonFinite {
        component: &'static str,
    },
    /// Ignored because of the e-stop; `count` commands ignored since it began.
    EStopped {
        count: u64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stopping {
    Normal,
    /// E-stopped: land, ignore commands.
    Stopped,
    /// Reset, but no command since: keep landing.
    Reset,
}

#[derive(Debug, Clone)]
pub struct CommandGate {
    watchdog: Watchdog,
    max_velocity: Vector3<f64>,
    max_yaw_rate: f64,
    /// The command in force and where it came from.
    last: Option<(Setpoint, ControlSource)>,
    /// The watchdog's clock: the last accepted command, or the episode's start.
    last_at: Instant,
    stop: Stopping,
    ignored: u64,
}

impl CommandGate {
    pub fn new(watchdog: Watchdog, limits: &VehicleLimits, now: Instant) -> CommandGate {
        CommandGate {
            watchdog,
            max_velocity: Vector3::from(limits.max_velocity_m_s).map(finite_limit),
            max_yaw_rate: finite_limit(limits.max_yaw_rate_deg_s.to_radians()),
            last: None,
            last_at: now,
            stop: Stopping::Normal,
            ignored: 0,
        }
    }

    /// Offers a command received at `now`.
    pub fn command(&mut self, command: &VehicleCommand, now: Instant) -> Accepted {
        let v = &command.velocity;
        let components = [
            ("velocity.vx_m_s", v.vx_m_s),
            ("velocity.vy_m_s", v.vy_m_s),
            ("velocity.vz_m_s", v.vz_m_s),
            ("velocity.yaw_rate_rad_s", v.yaw_rate_rad_s),
        ];
        if let Some(&(component, _)) = components.iter().find(|(_, c)| !c.is_finite()) {
            return Accepted::NonFinite { component };
        }
        if self.stop == Stopping::Stopped {
            self.ignored = self.ignored.saturating_add(1);
            return Accepted::EStopped {
                count: self.ignored,
            };
        }
        let max = self.max_velocity;
        let setpoint = Setpoint {
            velocity_body: Vector3::new(
                v.vx_m_s.clamp(-max.x, max.x),
                v.vy_m_s.clamp(-max.y, max.y),
                v.vz_m_s.clamp(-max.z, max.z),
            ),
            yaw_rate: v
                .yaw_rate_rad_s
                .clamp(-self.max_yaw_rate, self.max_yaw_rate),
            mode: command.mode,
        };
        self.last = Some((setpoint, command.source));
        self.last_at = now;
        self.stop = Stopping::Normal;
        Accepted::Yes
    }

    /// A new episode began at `now`: the old command is forgotten and the watchdog starts over
    /// (the new vehicle hovers until it is commanded). An e-stop stays.
    pub fn episode_started(&mut self, now: Instant) {
        self.last = None;
        self.last_at = now;
        if self.stop == Stopping::Reset {
            self.stop = Stopping::Normal;
        }
    }

    /// Enters the e-stop; false if it already was.
    pub fn estop(&mut self) -> bool {
        let entered = self.stop != Stopping::Stopped;
        if entered {
            self.ignored = 0;
        }
        self.stop = Stopping::Stopped;
        self.last = None;
        entered
    }

    /// Leaves the e-stop; false if it was not in one.
    pub fn reset(&mut self) -> bool {
        if self.stop != Stopping::Stopped {
            return false;
        }
        self.stop = Stopping::Reset;
        true
    }

    pub fn is_estopped(&self) -> bool {
        self.stop == Stopping::Stopped
    }

    /// The watchdog's stage at `now` (for the vehicle's state and the logs).
    pub fn hold(&self, now: Instant) -> Hold {
        self.watchdog
            .hold(now.saturating_duration_since(self.last_at))
    }

    pub fn control(&self, now: Instant) -> Control {
        if self.stop != Stopping::Normal {
            return Control::Stopped;
        }
        match (self.last, self.hold(now)) {
            (_, Hold::Land) => Control::Land,
            (None, _) | (_, Hold::Hover) => Control::Hover,
            (Some((setpoint, _)), Hold::None) => Control::Execute(setpoint),
        }
    }

    /// Who commands the vehicle, as its state reports it: `Estop` while e-stopped.
    pub fn source(&self) -> ControlSource {
        match (self.stop, self.last) {
            (Stopping::Stopped, _) => ControlSource::Estop,
            (_, Some((_, source))) => source,
            (_, None) => ControlSource::None,
        }
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use hitl_schemas::Velocity;
    use proptest::prelude::*;

    use super::*;

    fn limits() -> VehicleLimits {
        VehicleLimits {
            radius_m: 0.2,
            max_velocity_m_s: [1.5, 1.5, 1.0],
            max_yaw_rate_deg_s: 90.0,
            response_time_s: 0.25,
        }
    }

    fn gate(t0: Instant) -> CommandGate {
        let watchdog = Watchdog {
            command_timeout: Duration::from_millis(300),
            land_timeout: Duration::from_secs(5),
        };
        CommandGate::new(watchdog, &limits(), t0)
    }

    fn fly(vx: f64, vy: f64, vz: f64, yaw_rate: f64) -> VehicleCommand {
        VehicleCommand {
            mode: FlightMode::Velocity,
            velocity: Velocity {
                vx_m_s: vx,
                vy_m_s: vy,
                vz_m_s: vz,
                yaw_rate_rad_s: yaw_rate,
            },
            source: ControlSource::Policy,
            ..VehicleCommand::default()
        }
    }

    fn ms(n: u64) -> Duration {
        Duration::from_millis(n)
    }

    #[test]
    fn commands_are_clamped_and_the_watchdog_hovers_then_lands() {
        let t0 = Instant::now();
        let mut g = gate(t0);
        assert_eq!(g.control(t0), Control::Hover, "nothing commanded yet");
        assert_eq!(g.command(&fly(9.0, -9.0, 0.5, 9.0), t0), Accepted::Yes);
        let Control::Execute(s) = g.control(t0 + ms(100)) else {
            panic!("a fresh command is executed");
        };
        assert_eq!(s.velocity_body, Vector3::new(1.5, -1.5, 0.5));
        assert!((s.yaw_rate - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(g.source(), ControlSource::Policy);
        assert_eq!(g.control(t0 + ms(300)), Control::Hover);
        assert_eq!(g.control(t0 + ms(5000)), Control::Land);
    }

    #[test]
    fn a_non_finite_command_counts_as_no_command() {
        let t0 = Instant::now();
        let mut g = gate(t0);
        g.command(&fly(1.0, 0.0, 0.0, 0.0), t0);
        for (at, (bad, component)) in (1..).zip([
            (fly(f64::NAN, 0.0, 0.0, 0.0), "velocity.vx_m_s"),
            (fly(0.0, f64::INFINITY, 0.0, 0.0), "velocity.vy_m_s"),
            (fly(0.0, 0.0, f64::NEG_INFINITY, 0.0), "velocity.vz_m_s"),
            (fly(0.0, 0.0, 0.0, f64::NAN), "velocity.yaw_rate_rad_s"),
        ]) {
            assert_eq!(
                g.command(&bad, t0 + ms(100 * at)),
                Accepted::NonFinite { component }
            );
        }
        // The last good command still ages: the watchdog hovers 300 ms after it.
        assert!(matches!(g.control(t0 + ms(250)), Control::Execute(_)));
        assert_eq!(g.control(t0 + ms(400)), Control::Hover);
    }

    #[test]
    fn an_estop_lands_ignores_commands_and_a_reset_needs_a_fresh_command() {
        let t0 = Instant::now();
        let mut g = gate(t0);
        g.command(&fly(1.0, 0.0, 0.0, 0.0), t0);
        assert!(g.estop());
        assert!(!g.estop(), "a second e-stop changes nothing");
        assert_eq!(g.control(t0 + ms(10)), Control::Stopped);
        assert_eq!(g.source(), ControlSource::Estop);
        assert_eq!(
            g.command(&fly(1.0, 0.0, 0.0, 0.0), t0 + ms(20)),
            Accepted::EStopped { count: 1 }
        );
        assert_eq!(
            g.command(&fly(1.0, 0.0, 0.0, 0.0), t0 + ms(30)),
            Accepted::EStopped { count: 2 }
        );
        // An episode start does not end an e-stop.
        g.episode_started(t0 + ms(40));
        assert_eq!(g.control(t0 + ms(50)), Control::Stopped);
        assert!(g.reset());
        assert!(!g.reset(), "nothing left to reset");
        assert!(!g.is_estopped());
        // Reset: still landing, the old command is not resumed.
        assert_eq!(g.control(t0 + ms(60)), Control::Stopped);
        assert_eq!(
            g.command(&fly(0.5, 0.0, 0.0, 0.0), t0 + ms(70)),
            Accepted::Yes
        );
        let Control::Execute(s) = g.control(t0 + ms(80)) else {
            panic!("a command after the reset is obeyed");
        };
        assert_eq!(s.velocity_body.x, 0.5);
    }

    #[test]
    fn a_new_episode_forgets_the_command_and_restarts_the_watchdog() {
        let t0 = Instant::now();
        let mut g = gate(t0);
        g.command(&fly(1.0, 0.0, 0.0, 0.0), t0);
        let t1 = t0 + ms(10_000);
        assert_eq!(g.control(t1), Control::Land);
        g.episode_started(t1);
        assert_eq!(g.control(t1 + ms(10)), Control::Hover);
        assert_eq!(g.source(), ControlSource::None);
    }

    fn any_mode() -> impl Strategy<Value = FlightMode> {
        prop_oneof![
            Just(FlightMode::Landed),
            Just(FlightMode::TakingOff),
            Just(FlightMode::Hover),
            Just(FlightMode::Velocity),
            Just(FlightMode::Landing),
            Just(FlightMode::Kill),
        ]
    }

    proptest! {
        #![proptest_config(hitl_testkit::proptest_config())]

        /// Whatever arrives, in whatever order with e-stops between: the setpoint the vehicle
        /// model gets is finite and within the limits.
        #[test]
        fn no_non_finite_or_excessive_setpoint_reaches_the_vehicle(
            commands in prop::collection::vec(
                (prop::num::f64::ANY, prop::num::f64::ANY, prop::num::f64::ANY,
                 prop::num::f64::ANY, any_mode(), 0u8..10),
                1..40,
            ),
        ) {
            let t0 = Instant::now();
            let mut g = gate(t0);
            let l = limits();
            for (i, (vx, vy, vz, yaw, mode, action)) in commands.into_iter().enumerate() {
                let now = t0 + ms(50 * i as u64);
                match action {
                    0 => { g.estop(); }
                    1 => { g.reset(); }
                    _ => {
                        let command = VehicleCommand { mode, ..fly(vx, vy, vz, yaw) };
                        g.command(&command, now);
                    }
                }
                let s = g.control(now).setpoint();
                prop_assert!(s.velocity_body.iter().all(|c| c.is_finite()));
                prop_assert!(s.yaw_rate.is_finite());
                for k in 0..3 {
                    prop_assert!(s.velocity_body[k].abs() <= l.max_velocity_m_s[k]);
                }
                prop_assert!(s.yaw_rate.abs() <= l.max_yaw_rate_deg_s.to_radians());
                if g.is_estopped() {
                    prop_assert_eq!(s.mode, FlightMode::Landing);
                }
            }
        }
    }
}
