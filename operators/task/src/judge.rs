//! The episode judge (the thesis's Environment, §3 and §5.2.3), pure: fed the arbiter's
//! episode events, vehicle states, features and the time, it says how each episode ended.
//!
//! The arbiter starts episodes; the vehicle confirms a reset by reporting the new episode id
//! in its state, stamped after the start. Only data stamped after that counts, so frames from
//! before the reset never judge the new episode.
//!
//! Everything here comes from peers and may be garbage. Stamps are the senders' wall clocks:
//! one further ahead of the receipt time than [`STAMP_SLACK_NS`] is refused ([`Absurd`]), as is
//! an area that is no fraction of the image; all time arithmetic saturates, so `u64::MAX`
//! and time going backwards never overflow, and a refused message changes nothing.

use std::fmt;

use hitl_schemas::{EpisodeEvent, EpisodeEventKind, Features, TaskOutcome, VehicleState};

/// How far a sender's clock may be off ours (ahead of the receipt time, or behind the start
/// it confirms). Beyond it a stamp is garbage or a clock that needs syncing, and judging by
/// it would be wrong: a state stamped `u64::MAX` would start an episode that never times out.
pub const STAMP_SLACK_NS: u64 = 1_000_000_000;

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

/// Why a message was refused: the judge cannot use it, and it changed nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Absurd {
    /// Stamped further ahead of its receipt than [`STAMP_SLACK_NS`].
    FromTheFuture { stamp_ns: u64, received_ns: u64 },
    /// A valid detection without its area value (`index` into `values`).
    NoArea { index: usize, len: usize },
    /// A valid detection whose area is not a finite fraction in [0, 1].
    Area(f32),
}

impl fmt::Display for Absurd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Absurd::FromTheFuture {
                stamp_ns,
                received_ns,
            } => write!(
                f,
                "stamp_ns {stamp_ns} is {:.3} s after it arrived (a clock more than {} s ahead)",
                ns_to_s(stamp_ns.saturating_sub(received_ns)),
                ns_to_s(STAMP_SLACK_NS)
            ),
            Absurd::NoArea { index, len } => {
                write!(f, "valid, but no area at values[{index}] ({len} values)")
            }
            Absurd::Area(area) => write!(f, "area {area} is not a fraction of the image"),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Phase {
    /// No episode: between episodes, or the running one was judged.
    Idle,
    /// The arbiter started episode `id` (first heard at `asked_ns`); waiting for the vehicle
    /// to confirm its reset.
    Starting { id: u64, asked_ns: u64 },
    Running {
        id: u64,
        started_ns: u64,
        seen_ns: u64,
        best_area: f32,
    },
}

#[derive(Debug, Clone, PartialEq)]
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

    /// An episode event from the arbiter, received at `now_ns`: a start, or an end it decided
    /// itself. The others (interventions, saves) do not concern the judge.
    pub fn on_episode(&mut self, event: &EpisodeEvent, now_ns: u64) -> Option<Verdict> {
        match event.kind {
            EpisodeEventKind::Started => {
                self.on_started(event.episode_id, now_ns);
                None
            }
            EpisodeEventKind::Ended | EpisodeEventKind::Discarded => {
                self.on_ended(event.episode_id, event.outcome, now_ns)
            }
            EpisodeEventKind::InterventionStarted
            | EpisodeEventKind::InterventionEnded
            | EpisodeEventKind::Saved => None,
        }
    }

    /// The arbiter started episode `id` (a repeated start of the same episode changes nothing).
    pub fn on_started(&mut self, id: u64, now_ns: u64) {
        match self.phase {
            Phase::Starting { id: current, .. } | Phase::Running { id: current, .. }
                if current == id => {}
            Phase::Idle if self.judged == Some(id) => {}
            _ => {
                self.phase = Phase::Starting {
                    id,
                    asked_ns: now_ns,
                }
            }
        }
    }

    /// The arbiter ended episode `id` itself (the human's end button, a failsafe, an e-stop)
    /// with `outcome`: if it was still being judged, that is its verdict, so every episode
    /// started gets exactly one.
    pub fn on_ended(&mut self, id: u64, outcome: TaskOutcome, now_ns: u64) -> Option<Verdict> {
        let started_ns = match self.phase {
            Phase::Starting { id: current, .. } if current == id => now_ns,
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

    /// A vehicle state received at `received_ns`.
    pub fn on_state(
        &mut self,
        state: &VehicleState,
        received_ns: u64,
    ) -> Result<Option<Verdict>, Absurd> {
        let t = plausible(state.header.stamp_ns, received_ns)?;
        Ok(match self.phase {
            // Stamped before the start (beyond the slack): the vehicle's state from before the
            // reset, which cannot confirm it.
            Phase::Starting { id, asked_ns }
                if state.episode_id == id
                    && !state.collided
                    && t.saturating_add(STAMP_SLACK_NS) >= asked_ns =>
            {
                self.phase = Phase::Running {
                    id,
                    started_ns: t,
                    seen_ns: t,
                    best_area: 0.0,
                };
                None
            }
            Phase::Running { id, started_ns, .. } if state.episode_id == id && state.collided => {
                let elapsed = t.saturating_sub(started_ns);
                Some(self.end(
                    id,
                    TaskOutcome::Collision,
                    elapsed,
                    "the vehicle collided".into(),
                ))
            }
            _ => None,
        })
    }

    /// A feature vector received at `received_ns`.
    pub fn on_features(
        &mut self,
        features: &Features,
        received_ns: u64,
    ) -> Result<Option<Verdict>, Absurd> {
        let t = plausible(features.header.stamp_ns, received_ns)?;
        let area = if features.valid {
            Some(area_of(features)?)
        } else {
            None
        };
        let Phase::Running {
            id,
            started_ns,
            ref mut seen_ns,
            ref mut best_area,
        } = self.phase
        else {
            return Ok(None);
        };
        if t < started_ns {
            return Ok(None); // rendered before the reset
        }
        let elapsed = t.saturating_sub(started_ns);
        if let Some(area) = area {
            *seen_ns = t;
            *best_area = best_area.max(area);
            if area >= self.rules.success_area {
                let detail = format!("the tag covers {:.1} % of the image", area * 100.0);
                return Ok(Some(self.end(id, TaskOutcome::Success, elapsed, detail)));
            }
        } else if t.saturating_sub(*seen_ns) > self.rules.lost_ns {
            let detail = format!(
                "the tag was out of sight for {:.1} s",
                ns_to_s(t.saturating_sub(*seen_ns))
            );
            return Ok(Some(self.end(id, TaskOutcome::TargetLost, elapsed, detail)));
        }
        Ok(None)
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

/// `stamp_ns`, unless it is further ahead of `received_ns` than the slack.
fn plausible(stamp_ns: u64, received_ns: u64) -> Result<u64, Absurd> {
    if stamp_ns > received_ns.saturating_add(STAMP_SLACK_NS) {
        return Err(Absurd::FromTheFuture {
            stamp_ns,
            received_ns,
        });
    }
    Ok(stamp_ns)
}

/// The tag's area fraction of a valid detection: the feature named `area`, else the 9th value.
pub fn area_of(features: &Features) -> Result<f32, Absurd> {
    let index = features.names.iter().position(|n| n == "area").unwrap_or(8);
    let len = features.values.len();
    let area = *features
        .values
        .get(index)
        .ok_or(Absurd::NoArea { index, len })?;
    if (0.0..=1.0).contains(&area) {
        Ok(area)
    } else {
        Err(Absurd::Area(area))
    }
}

fn ns_to_s(ns: u64) -> f64 {
    ns as f64 / 1e9
}

#[cfg(test)]
mod tests;
