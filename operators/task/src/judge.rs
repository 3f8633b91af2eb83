//! The episode judge (the thesis's Environment, §3 and §5.2.3), pure: fed the arbiter's
//! episode starts and ends, vehicle states, features and the time, it says how each episode
//! ended.
//!
//! The arbiter starts episodes; the vehicle confirms a reset by reporting the new episode id
//! in its state. Only data stamped after that counts, so frames from before the reset never
//! judge the new episode.

use hitl_schemas::{Features, TaskOutcome, VehicleState};

/// When an episode succeeds or fails.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rules {
    /// Success once the tag covers this fraction of the image.
    pub success_area: f32,
    pub timeout_ns: u64,
    /// Failure when the tag has not been seen for this long.
    pub lost_ns: u64,
}

/// How an episode ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    pub id: u64,
    pub outcome: TaskOutcome,
    pub elapsed_s: f64,
    pub detail: String,
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    /// No episode: between episodes, or the running one was judged.
    Idle,
    /// The arbiter started episode `id`; waiting for the vehicle to confirm its reset.
    Starting { id: u64 },
    Running {
        id: u64,
        started_ns: u64,
        seen_ns: u64,
        best_area: f32,
    },
}

#[derive(Debug, Clone)]
pub struct Judge {
    rules: Rules,
    phase: Phase,
    /// The episode judged last: a late repeat of its start must not judge it again.
    judged: Option<u64>,
}

impl Judge {
    pub fn new(rules: Rules) -> Judge {
        Judge {
            rules,
            phase: Phase::Idle,
            judged: None,
        }
    }

    /// The episode being judged now, with its start stamp.
    pub fn running(&self) -> Option<(u64, u64)> {
        match self.phase {
            Phase::Running { id, started_ns, .. } => Some((id, started_ns)),
            _ => None,
        }
    }

    /// The arbiter started episode `id` (a repeated start of the same episode changes nothing).
    pub fn on_started(&mut self, id: u64) {
        match self.phase {
            Phase::Starting { id: current } | Phase::Running { id: current, .. }
                if current == id => {}
            Phase::Idle if self.judged == Some(id) => {}
            _ => self.phase = Phase::Starting { id },
        }
    }

    /// The arbiter ended episode `id` itself (the human's end button, a failsafe, an e-stop)
    /// with `outcome`: if it was still being judged, that is its verdict, so every episode
    /// started gets exactly one.
    pub fn on_ended(&mut self, id: u64, outcome: TaskOutcome, now_ns: u64) -> Option<Verdict> {
        let started_ns = match self.phase {
            Phase::Starting { id: current } if current == id => now_ns,
            Phase::Running {
                id: current,
                started_ns,
                ..
            } if current == id => started_ns,
            _ => return None,
        };
        let outcome = match outcome {
            TaskOutcome::Running => TaskOutcome::Aborted,
            other => other,
        };
        Some(self.end(
            id,
            outcome,
            now_ns.saturating_sub(started_ns),
            "ended by the arbiter".into(),
        ))
    }

    pub fn on_state(&mut self, state: &VehicleState) -> Option<Verdict> {
        match self.phase {
            Phase::Starting { id } if state.episode_id == id && !state.collided => {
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
                ))
            }
            _ => None,
        }
    }

    pub fn on_features(&mut self, features: &Features) -> Option<Verdict> {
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
                return Some(self.end(id, TaskOutcome::Success, elapsed, detail));
            }
        } else if t.saturating_sub(*seen_ns) > self.rules.lost_ns {
            let detail = format!(
                "the tag was out of sight for {:.1} s",
                ns_to_s(t.saturating_sub(*seen_ns))
            );
            return Some(self.end(id, TaskOutcome::TargetLost, elapsed, detail));
        }
        None
    }

    /// Advances time: times out the running episode.
    pub fn on_time(&mut self, now_ns: u64) -> Option<Verdict> {
        match self.phase {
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
                    now_ns.saturating_sub(started_ns),
                    detail,
                ))
            }
            _ => None,
        }
    }

    fn end(&mut self, id: u64, outcome: TaskOutcome, elapsed_ns: u64, detail: String) -> Verdict {
        self.phase = Phase::Idle;
        self.judged = Some(id);
        Verdict {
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
        let mut judge = Judge::new(rules());
        judge.on_started(1);
        assert_eq!(judge.on_state(&state(1, false, t + 10)), None);
        assert_eq!(judge.running(), Some((1, t + 10)));
        judge
    }

    fn outcome(verdict: Option<Verdict>) -> Option<TaskOutcome> {
        verdict.map(|v| v.outcome)
    }

    #[test]
    fn success_when_the_tag_is_big_enough() {
        let mut judge = started(100);
        assert_eq!(judge.on_features(&features(Some(0.02), 200)), None);
        assert_eq!(
            outcome(judge.on_features(&features(Some(0.09), 300))),
            Some(TaskOutcome::Success)
        );
        assert_eq!(
            judge.running(),
            None,
            "judged once, then idle until the next start"
        );
    }

    #[test]
    fn frames_from_before_the_reset_are_ignored() {
        let mut judge = started(100);
        assert_eq!(judge.on_features(&features(Some(0.5), 50)), None);
        assert!(judge.running().is_some());
    }

    #[test]
    fn the_old_episode_state_does_not_start_the_new_one() {
        let mut judge = Judge::new(rules());
        judge.on_started(4);
        assert_eq!(judge.on_state(&state(3, false, 5)), None);
        assert_eq!(judge.running(), None);
        judge.on_started(4); // the arbiter repeats the start: nothing changes
        assert_eq!(judge.on_state(&state(4, false, 6)), None);
        assert_eq!(judge.running(), Some((4, 6)));
    }

    #[test]
    fn an_episode_the_arbiter_ended_is_reported_as_it_ended_and_not_judged_again() {
        let mut judge = started(0);
        let verdict = judge.on_ended(1, TaskOutcome::Aborted, S).unwrap();
        assert_eq!((verdict.id, verdict.outcome), (1, TaskOutcome::Aborted));
        assert_eq!(judge.on_time(60 * S), None);
        assert_eq!(judge.on_features(&features(Some(0.5), S)), None);
        assert_eq!(judge.on_ended(1, TaskOutcome::Aborted, 2 * S), None, "once");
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
        #![proptest_config(ProptestConfig::with_cases(10_000))]
        /// Whatever arrives, in whatever order, with whatever stamps: no panic, each episode is
        /// judged at most once, and only the episode the arbiter started last is judged.
        #[test]
        fn each_episode_is_judged_once_and_only_the_started_one(events in prop::collection::vec((0u8..5, 0u64..4, any::<bool>(), prop::option::of(0f32..0.2), any::<u64>()), 1..300)) {
            let mut judge = Judge::new(rules());
            let (mut started, mut judged) = (None, Vec::new());
            for (kind, episode, collided, area, t) in events {
                let verdict = match kind {
                    0 => judge.on_time(t),
                    1 => judge.on_state(&state(episode, collided, t)),
                    2 => judge.on_features(&features(area, t)),
                    3 => { judge.on_started(episode); if started != Some(episode) { judged.retain(|&e| e != episode); } started = Some(episode); None }
                    _ => judge.on_ended(episode, TaskOutcome::Aborted, t),
                };
                if let Some(v) = verdict {
                    prop_assert_eq!(Some(v.id), started, "judged an episode that was not started last");
                    prop_assert!(!judged.contains(&v.id), "episode {} judged twice", v.id);
                    prop_assert!(v.elapsed_s.is_finite() && v.elapsed_s >= 0.0);
                    judged.push(v.id);
                }
            }
        }
    }
}
