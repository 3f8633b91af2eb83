//! The episode judge (the thesis's Environment, §3 and §5.2.3), pure: fed vehicle states,
//! features and the time, it says when to start an episode and how each one ended.
//!
//! An episode starts when the task asks the vehicle to reset and the vehicle reports that it has
//! (its state carries the new episode id). Only data stamped after that counts, so frames from
//! before the reset never judge the new episode.

use hitl_schemas::{Features, TaskOutcome, VehicleState};

/// When an episode succeeds or fails.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rules {
    /// Success once the tag covers this fraction of the image.
    pub success_area: f32,
    pub timeout_ns: u64,
    /// Failure when the tag has not been seen for this long.
    pub lost_ns: u64,
    /// Pause between one episode's end and the next one's start.
    pub reset_delay_ns: u64,
    /// Ask the vehicle again if it has not reset after this long.
    pub restart_after_ns: u64,
}

/// What the judge wants done.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Ask the vehicle to reset for episode `id`.
    Start { id: u64 },
    /// Episode `id` is over.
    End {
        id: u64,
        outcome: TaskOutcome,
        elapsed_s: f64,
        detail: String,
    },
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    /// Asked the vehicle to reset at `asked_ns`; waiting for it to confirm.
    Starting { id: u64, asked_ns: u64 },
    Running {
        id: u64,
        started_ns: u64,
        seen_ns: u64,
        best_area: f32,
    },
    /// Between episodes: the next one starts at `at_ns`.
    Resetting { next: u64, at_ns: u64 },
}

#[derive(Debug, Clone)]
pub struct Judge {
    rules: Rules,
    phase: Phase,
}

impl Judge {
    /// A judge whose first episode is `first` and starts at `now_ns`.
    pub fn new(rules: Rules, first: u64, now_ns: u64) -> Judge {
        Judge {
            rules,
            phase: Phase::Resetting {
                next: first,
                at_ns: now_ns,
            },
        }
    }

    /// The episode running now, with its start stamp.
    pub fn running(&self) -> Option<(u64, u64)> {
        match self.phase {
            Phase::Running { id, started_ns, .. } => Some((id, started_ns)),
            _ => None,
        }
    }

    pub fn on_state(&mut self, state: &VehicleState) -> Option<Action> {
        match self.phase {
            Phase::Starting { id, .. } if state.episode_id == id && !state.collided => {
                let t = state.header.stamp_ns;
                self.phase = Phase::Running {
                    id,
                    started_ns: t,
                    seen_ns: t,
                    best_area: 0.0,
                };
                None
            }
            Phase::Running { id, started_ns, .. } if state.episode_id == id && state.collided => {
                let elapsed = state.header.stamp_ns.saturating_sub(started_ns);
                Some(self.end(
                    id,
                    TaskOutcome::Collision,
                    elapsed,
                    "the vehicle collided".into(),
                    state.header.stamp_ns,
                ))
            }
            _ => None,
        }
    }

    pub fn on_features(&mut self, features: &Features) -> Option<Action> {
        let Phase::Running {
            id,
            started_ns,
            ref mut seen_ns,
            ref mut best_area,
        } = self.phase
        else {
            return None;
        };
        let t = features.header.stamp_ns;
        if t < started_ns {
            return None; // rendered before the reset
        }
        let elapsed = t - started_ns;
        if features.valid {
            *seen_ns = t;
            let area = area_of(features);
            *best_area = best_area.max(area);
            if area >= self.rules.success_area {
                let detail = format!("the tag covers {:.1} % of the image", area * 100.0);
                return Some(self.end(id, TaskOutcome::Success, elapsed, detail, t));
            }
        } else if t.saturating_sub(*seen_ns) > self.rules.lost_ns {
            let detail = format!(
                "the tag was out of sight for {:.1} s",
                ns_to_s(t - *seen_ns)
            );
            return Some(self.end(id, TaskOutcome::TargetLost, elapsed, detail, t));
        }
        None
    }

    /// Advances time: starts episodes, times out running ones.
    pub fn on_time(&mut self, now_ns: u64) -> Option<Action> {
        match self.phase {
            Phase::Resetting { next, at_ns } if now_ns >= at_ns => {
                self.phase = Phase::Starting {
                    id: next,
                    asked_ns: now_ns,
                };
                Some(Action::Start { id: next })
            }
            Phase::Starting { id, asked_ns }
                if now_ns.saturating_sub(asked_ns) > self.rules.restart_after_ns =>
            {
                self.phase = Phase::Starting {
                    id,
                    asked_ns: now_ns,
                };
                Some(Action::Start { id })
            }
            Phase::Running {
                id,
                started_ns,
                best_area,
                ..
            } if now_ns.saturating_sub(started_ns) > self.rules.timeout_ns => {
                let detail = format!(
                    "no success within {:.0} s (the tag covered at most {:.1} %)",
                    ns_to_s(self.rules.timeout_ns),
                    best_area * 100.0
                );
                Some(self.end(
                    id,
                    TaskOutcome::Timeout,
                    now_ns - started_ns,
                    detail,
                    now_ns,
                ))
            }
            _ => None,
        }
    }

    fn end(
        &mut self,
        id: u64,
        outcome: TaskOutcome,
        elapsed_ns: u64,
        detail: String,
        now_ns: u64,
    ) -> Action {
        self.phase = Phase::Resetting {
            next: id + 1,
            at_ns: now_ns + self.rules.reset_delay_ns,
        };
        Action::End {
            id,
            outcome,
            elapsed_s: ns_to_s(elapsed_ns),
            detail,
        }
    }
}

/// The tag's area fraction: the feature named `area`, else the 9th value.
pub fn area_of(features: &Features) -> f32 {
    let index = features.names.iter().position(|n| n == "area").unwrap_or(8);
    features
        .values
        .get(index)
        .copied()
        .filter(|a| a.is_finite())
        .unwrap_or(0.0)
}

fn ns_to_s(ns: u64) -> f64 {
    ns as f64 / 1e9
}

#[cfg(test)]
mod tests {
    use hitl_schemas::Header;
    use proptest::prelude::*;

    use super::*;

    const S: u64 = 1_000_000_000;

    fn rules() -> Rules {
        Rules {
            success_area: 0.08,
            timeout_ns: 30 * S,
            lost_ns: 2 * S,
            reset_delay_ns: S / 2,
            restart_after_ns: 2 * S,
        }
    }

    fn state(episode_id: u64, collided: bool, t: u64) -> VehicleState {
        VehicleState {
            header: Header {
                seq: 0,
                stamp_ns: t,
            },
            episode_id,
            collided,
            ..VehicleState::default()
        }
    }

    fn features(area: Option<f32>, t: u64) -> Features {
        Features {
            header: Header {
                seq: 0,
                stamp_ns: t,
            },
            values: vec![0.5; 8]
                .into_iter()
                .chain([area.unwrap_or(0.0)])
                .collect(),
            names: vec![],
            valid: area.is_some(),
            source_seq: 0,
            trace: Default::default(),
        }
    }

    fn started(t: u64) -> Judge {
        let mut judge = Judge::new(rules(), 1, t);
        assert_eq!(judge.on_time(t), Some(Action::Start { id: 1 }));
        assert_eq!(judge.on_state(&state(1, false, t + 10)), None);
        assert_eq!(judge.running(), Some((1, t + 10)));
        judge
    }

    fn outcome(action: Option<Action>) -> Option<TaskOutcome> {
        match action {
            Some(Action::End { outcome, .. }) => Some(outcome),
            _ => None,
        }
    }

    #[test]
    fn success_when_the_tag_is_big_enough() {
        let mut judge = started(100);
        assert_eq!(judge.on_features(&features(Some(0.02), 200)), None);
        assert_eq!(
            outcome(judge.on_features(&features(Some(0.09), 300))),
            Some(TaskOutcome::Success)
        );
        // Next episode after the reset delay.
        assert_eq!(judge.on_time(300 + S / 4), None);
        assert_eq!(judge.on_time(300 + S), Some(Action::Start { id: 2 }));
    }

    #[test]
    fn frames_from_before_the_reset_are_ignored() {
        let mut judge = started(100);
        assert_eq!(judge.on_features(&features(Some(0.5), 50)), None);
        assert!(judge.running().is_some());
    }

    #[test]
    fn the_old_episode_state_does_not_start_the_new_one() {
        let mut judge = Judge::new(rules(), 4, 0);
        judge.on_time(0);
        assert_eq!(judge.on_state(&state(3, false, 5)), None);
        assert_eq!(judge.running(), None);
        // Asked again when the vehicle does not answer.
        assert_eq!(judge.on_time(3 * S), Some(Action::Start { id: 4 }));
    }

    #[test]
    fn failures() {
        let mut judge = started(0);
        assert_eq!(
            outcome(judge.on_state(&state(1, true, S))),
            Some(TaskOutcome::Collision)
        );

        let mut judge = started(0);
        assert_eq!(judge.on_features(&features(None, S)), None);
        assert_eq!(
            outcome(judge.on_features(&features(None, 3 * S))),
            Some(TaskOutcome::TargetLost)
        );

        let mut judge = started(0);
        judge.on_features(&features(Some(0.01), S));
        assert_eq!(outcome(judge.on_time(31 * S)), Some(TaskOutcome::Timeout));
    }

    proptest! {
        /// Whatever arrives, each episode ends at most once and episodes start in order.
        #[test]
        fn episodes_end_once_and_start_in_order(events in prop::collection::vec((0u8..3, 0u64..4, any::<bool>(), prop::option::of(0f32..0.2)), 1..300)) {
            let mut judge = Judge::new(rules(), 1, 0);
            let (mut t, mut expected_start, mut ended) = (0u64, 1u64, Vec::new());
            for (kind, episode, collided, area) in events {
                t += S / 10;
                let action = match kind {
                    0 => judge.on_time(t),
                    1 => judge.on_state(&state(episode, collided, t)),
                    _ => judge.on_features(&features(area, t)),
                };
                match action {
                    // A restart repeats the id that has not ended yet.
                    Some(Action::Start { id }) => prop_assert_eq!(id, expected_start),
                    Some(Action::End { id, .. }) => {
                        prop_assert!(!ended.contains(&id), "episode {id} ended twice");
                        prop_assert_eq!(id, expected_start);
                        ended.push(id);
                        expected_start = id + 1;
                    }
                    None => {}
                }
            }
        }
    }
}
