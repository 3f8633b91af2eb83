//! The command watchdog: a vehicle that hears nothing holds still, then lands. Pure: the caller
//! passes the time since the last command.

use std::time::Duration;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hold {
    /// Commands are fresh: execute them.
    None,
    /// No command for `command_timeout`: hover in place.
    Hover,
    /// No command for `land_timeout`: land.
    Land,
}

#[derive(Debug, Clone, Copy)]
pub struct Watchdog {
    pub command_timeout: Duration,
    pub land_timeout: Duration,
}

impl Watchdog {
    pub fn hold(&self, since_last_command: Duration) -> Hold {
        if since_last_command >= self.land_timeout {
            Hold::Land
        } else if since_last_command >= self.command_timeout {
            Hold::Hover
        } else {
            Hold::None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresh_then_hover_then_land() {
        let w = Watchdog {
            command_timeout: Duration::from_millis(300),
            land_timeout: Duration::from_secs(5),
        };
        assert_eq!(w.hold(Duration::from_millis(100)), Hold::None);
        assert_eq!(w.hold(Duration::from_millis(300)), Hold::Hover);
        assert_eq!(w.hold(Duration::from_secs(6)), Hold::Land);
    }
}
