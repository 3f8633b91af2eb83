//! `--throttle OPERATOR/OUTPUT=HZ`: at most HZ messages a second of one output reach the view's
//! encoder (the rest are not decoded at all).

use std::{collections::HashMap, str::FromStr, time::Duration, time::Instant};

use crate::ViewError;

/// One output's rate limit.
#[derive(Debug, Clone, PartialEq)]
pub struct Throttle {
    /// `operator/output`.
    pub output: String,
    pub period: Duration,
}

impl FromStr for Throttle {
    type Err = ViewError;

    fn from_str(given: &str) -> Result<Self, ViewError> {
        let error = |reason| ViewError::Throttle {
            given: given.to_owned(),
            reason,
        };
        let (output, hz) = given.split_once('=').ok_or_else(|| error("no '='"))?;
        let output = output.trim_start_matches('/');
        match output.split_once('/') {
            Some((operator, name)) if !operator.is_empty() && !name.is_empty() => {}
            _ => return Err(error("the key is not OPERATOR/OUTPUT")),
        }
        let hz: f64 = hz.trim().parse().map_err(|_| error("HZ is not a number"))?;
        if !(hz.is_finite() && hz > 0.0) {
            return Err(error("HZ must be a positive number"));
        }
        let period = Duration::try_from_secs_f64(1.0 / hz).map_err(|_| error("HZ is too small"))?;
        Ok(Throttle {
            output: output.to_owned(),
            period,
        })
    }
}

/// Admits a message of an output when its period has passed since the last one admitted.
#[derive(Debug, Default)]
pub(crate) struct Gate {
    periods: HashMap<String, Duration>,
    last: HashMap<String, Instant>,
}

impl Gate {
    pub(crate) fn new(throttles: &[Throttle]) -> Gate {
        Gate {
            periods: throttles
                .iter()
                .map(|t| (t.output.clone(), t.period))
                .collect(),
            last: HashMap::new(),
        }
    }

    /// True when no output is throttled (every message goes on).
    pub(crate) fn is_open(&self) -> bool {
        self.periods.is_empty()
    }

    /// Whether a message of `output` (`operator/output`) arriving at `now` goes on.
    pub(crate) fn admit(&mut self, output: &str, now: Instant) -> bool {
        let Some(period) = self.periods.get(output) else {
            return true;
        };
        match self.last.get(output) {
            Some(last) if now.saturating_duration_since(*last) < *period => false,
            _ => {
                self.last.insert(output.to_owned(), now);
                true
            }
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    #[test]
    fn throttles_parse_and_refuse() {
        let t: Throttle = "sim/image=5".parse().unwrap();
        assert_eq!(t.output, "sim/image");
        assert_eq!(t.period, Duration::from_millis(200));
        let t: Throttle = "/sim/image=0.5".parse().unwrap();
        assert_eq!(
            (t.output.as_str(), t.period),
            ("sim/image", Duration::from_secs(2))
        );
        for bad in [
            "sim/image",
            "sim=5",
            "sim/image=0",
            "sim/image=-1",
            "sim/image=nan",
            "sim/image=x",
            "/image=5",
            "sim/image=1e-300",
        ] {
            assert!(bad.parse::<Throttle>().is_err(), "{bad}");
        }
    }

    #[test]
    fn a_gate_admits_one_message_a_period() {
        let mut gate = Gate::new(&["sim/image=10".parse().unwrap()]);
        let start = Instant::now();
        assert!(gate.admit("sim/image", start));
        assert!(!gate.admit("sim/image", start + Duration::from_millis(50)));
        assert!(gate.admit("arbiter/tick", start + Duration::from_millis(50)));
        assert!(gate.admit("sim/image", start + Duration::from_millis(100)));
    }
}
