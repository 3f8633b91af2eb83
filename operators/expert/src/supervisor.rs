//! How the scripted human supervises a rollout, as the thesis's pilots did (§5.3): hold the
//! deadman while the policy flies, take over when it drifts — the tag far off the nose, near the
//! image edge or out of view, or an obstacle close — and hand back once the vehicle is lined up
//! again, clear of obstacles. Pure: the caller passes what the pilot perceives and the time.

use crate::pilot::{bearing, Situation};

/// When the pilot takes over and hands back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// Take over when the tag is further than this off the nose (radians).
    pub takeover_bearing: f64,
    /// Hand back once the tag is within this of the nose (radians) …
    pub handback_bearing: f64,
    /// … for this long (ns).
    pub handback_after_ns: u64,
    /// Take over when an obstacle is closer than this (m); hand back only once further.
    pub takeover_obstacle_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Supervisor {
    thresholds: Thresholds,
    intervening: bool,
    lined_up_since: Option<u64>,
}

impl Supervisor {
    pub fn new(thresholds: Thresholds) -> Supervisor {
        Supervisor {
            thresholds,
            intervening: false,
            lined_up_since: None,
        }
    }

    /// New thresholds (`param set`), from the next decision on; whether it intervenes now stays.
    pub fn retune(&mut self, thresholds: Thresholds) {
        self.thresholds = thresholds;
    }

    /// Whether the pilot is flying the vehicle itself now.
    pub fn intervening(&self) -> bool {
        self.intervening
    }

    /// Watching the policy fly again (a new episode).
    pub fn reset(&mut self) {
        self.intervening = false;
        self.lined_up_since = None;
    }

    /// Updates the decision from what the pilot perceives at `now_ns` — the situation and how
    /// far the nearest obstacle is (`None`: none known); returns `intervening()`.
    pub fn update(&mut self, situation: &Situation, obstacle_m: Option<f64>, now_ns: u64) -> bool {
        let off = bearing(situation).abs();
        let t = &self.thresholds;
        // NaN counts as close: a pilot who cannot tell takes over.
        let close = obstacle_m.is_some_and(|d| d.is_nan() || d < t.takeover_obstacle_m);
        if !self.intervening {
            if off.is_nan() || off > t.takeover_bearing || close {
                // Also NaN: a pilot who cannot tell where the tag is takes over.
                self.intervening = true;
                self.lined_up_since = None;
            }
        } else if off < t.handback_bearing && !close {
            // A clock gone back restarts the wait: counting from a time still ahead would keep
            // the pilot flying until the clock caught up.
            let since = match self.lined_up_since {
                Some(since) if since <= now_ns => since,
                _ => *self.lined_up_since.insert(now_ns),
            };
            if now_ns.saturating_sub(since) >= t.handback_after_ns {
                self.intervening = false;
                self.lined_up_since = None;
            }
        } else {
            self.lined_up_since = None;
        }
        self.intervening
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Vector2, Vector3};
    use proptest::prelude::*;

    use super::*;

    const MS: u64 = 1_000_000;

    fn facing(yaw_deg: f64) -> Situation {
        Situation {
            position: Vector3::new(0.0, 0.0, 1.2),
            yaw: yaw_deg.to_radians(),
            tag_position: Vector3::new(6.0, 0.0, 1.2),
            tag_normal: Vector2::new(-1.0, 0.0),
        }
    }

    fn supervisor() -> Supervisor {
        Supervisor::new(Thresholds {
            takeover_bearing: 25f64.to_radians(),
            handback_bearing: 8f64.to_radians(),
            handback_after_ns: 500 * MS,
            takeover_obstacle_m: 0.6,
        })
    }

    #[test]
    fn an_obstacle_close_means_taking_over_until_clear() {
        let mut s = supervisor();
        assert!(
            !s.update(&facing(0.0), Some(2.0), 0),
            "lined up, obstacle far"
        );
        assert!(
            s.update(&facing(0.0), Some(0.5), 10 * MS),
            "obstacle close: takes over"
        );
        assert!(
            s.update(&facing(0.0), Some(0.5), 900 * MS),
            "still close: keeps flying"
        );
        assert!(
            s.update(&facing(0.0), Some(1.0), 1000 * MS),
            "clear, not yet long enough"
        );
        assert!(
            !s.update(&facing(0.0), Some(1.0), 1500 * MS),
            "clear and lined up 0.5 s"
        );
        assert!(
            s.update(&facing(0.0), Some(f64::NAN), 1600 * MS),
            "unknown distance: takes over"
        );
    }

    #[test]
    fn takes_over_on_drift_and_hands_back_once_lined_up_for_a_while() {
        let mut s = supervisor();
        assert!(
            !s.update(&facing(10.0), None, 0),
            "small error: keeps watching"
        );
        assert!(
            s.update(&facing(40.0), None, 10 * MS),
            "drifted: takes over"
        );
        assert!(
            s.update(&facing(15.0), None, 20 * MS),
            "between the thresholds: keeps flying"
        );
        assert!(
            s.update(&facing(2.0), None, 30 * MS),
            "lined up, not yet long enough"
        );
        assert!(s.update(&facing(2.0), None, 400 * MS));
        assert!(
            !s.update(&facing(1.0), None, 530 * MS),
            "lined up 0.5 s: hands back"
        );
    }

    #[test]
    fn a_clock_gone_back_restarts_the_handback_wait() {
        let mut s = supervisor();
        s.update(&facing(40.0), None, u64::MAX - 10);
        s.update(&facing(2.0), None, u64::MAX - 5);
        assert!(
            s.update(&facing(2.0), None, 1000 * MS),
            "the wait restarted at 1 s"
        );
        assert!(
            !s.update(&facing(2.0), None, 1500 * MS),
            "lined up 0.5 s since"
        );
    }

    #[test]
    fn drifting_again_restarts_the_handback_wait() {
        let mut s = supervisor();
        s.update(&facing(40.0), None, 0);
        s.update(&facing(2.0), None, 100 * MS);
        s.update(&facing(12.0), None, 300 * MS);
        assert!(
            s.update(&facing(2.0), None, 700 * MS),
            "the clock restarted at 700 ms"
        );
        assert!(!s.update(&facing(2.0), None, 1200 * MS));
    }

    proptest! {
        /// Any pose (also NaN), any time order: no panic, and a pilot who just took over is
        /// flying.
        #[test]
        fn never_panics(steps in prop::collection::vec((any::<f64>(), any::<u64>()), 1..100)) {
            let mut s = supervisor();
            for (yaw, t) in steps {
                let was = s.intervening();
                let now = s.update(&facing(yaw), None, t);
                if !was && now {
                    prop_assert!(s.intervening());
                }
            }
        }
    }
}
