//! What the machine produces, built from plain values: commands, velocities and events.
//! Also how it remembers its peers (the latest sample and when it came).

use hitl_schemas::{
    ControlSource, EpisodeEvent, EpisodeEventKind, EpisodeKind, FlightMode, InterventionCause,
    TaskOutcome, VehicleCommand, Velocity,
};

use super::Limits;

/// Axes (already sanitised to -1..1) times the vehicle's limits: finite and within them.
pub(super) fn velocity(axes: [f32; 4], limits: &Limits) -> Velocity {
    let [vx, vy, vz] = limits.max_velocity_m_s;
    Velocity {
        vx_m_s: f64::from(axes[0]) * vx,
        vy_m_s: f64::from(axes[1]) * vy,
        vz_m_s: f64::from(axes[2]) * vz,
        yaw_rate_rad_s: f64::from(axes[3]) * limits.max_yaw_rate_rad_s,
    }
}

pub(super) fn command(
    mode: FlightMode,
    velocity: Velocity,
    source: ControlSource,
) -> VehicleCommand {
    VehicleCommand {
        header: Default::default(),
        mode,
        velocity,
        source,
        chain: Default::default(),
    }
}

pub(super) fn event(
    episode_id: u64,
    kind: EpisodeEventKind,
    episode_kind: EpisodeKind,
    outcome: TaskOutcome,
    cause: InterventionCause,
) -> EpisodeEvent {
    EpisodeEvent {
        header: Default::default(),
        episode_id,
        kind,
        outcome,
        episode_kind,
        cause,
    }
}

/// What the machine knows of one peer: its latest sample, and when it arrived.
#[derive(Debug, Clone, Copy)]
pub(super) struct Link<T> {
    latest: Option<T>,
    /// `None` once no age can be told (never heard, or the clock went back since).
    heard_ns: Option<u64>,
    lost: bool,
}

impl<T: Copy> Link<T> {
    pub(super) fn new() -> Link<T> {
        Link {
            latest: None,
            heard_ns: None,
            lost: false,
        }
    }

    /// A sample arrived at `at_ns` (the caller keeps it ≤ the machine's clock). Data from a
    /// peer proves its link is up.
    pub(super) fn hear(&mut self, at_ns: u64, value: T) {
        self.latest = Some(value);
        self.heard_ns = Some(at_ns);
        self.lost = false;
    }

    pub(super) fn set_lost(&mut self, lost: bool) {
        self.lost = lost;
    }

    /// The clock went back: the latest sample's age is unknown, so it counts as stale until
    /// the next one.
    pub(super) fn expire(&mut self) {
        self.heard_ns = None;
    }

    /// The latest sample, however old.
    pub(super) fn latest(&self) -> Option<T> {
        self.latest
    }

    /// How old the latest sample is; `None` when there is none, its age is unknown or the
    /// link is lost.
    pub(super) fn age_ns(&self, now_ns: u64) -> Option<u64> {
        match self.heard_ns {
            Some(at) if !self.lost => Some(now_ns.saturating_sub(at)),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn velocity_within_limits() {
        let limits = Limits {
            max_velocity_m_s: [2.0, 1.0, 0.5],
            max_yaw_rate_rad_s: 1.0,
        };
        let v = velocity([1.0, -1.0, 0.5, -0.25], &limits);
        assert_eq!(
            (v.vx_m_s, v.vy_m_s, v.vz_m_s, v.yaw_rate_rad_s),
            (2.0, -1.0, 0.25, -0.25)
        );
    }

    #[test]
    fn a_lost_link_has_no_age() {
        let mut link = Link::new();
        assert_eq!(link.age_ns(5), None);
        link.hear(10, ());
        assert_eq!(link.age_ns(4), Some(0));
        assert_eq!(link.age_ns(u64::MAX), Some(u64::MAX - 10));
        link.set_lost(true);
        assert_eq!(link.age_ns(20), None);
        assert_eq!(link.latest(), Some(()));
        link.hear(30, ());
        assert_eq!(link.age_ns(35), Some(5));
        link.expire();
        assert_eq!(link.age_ns(35), None);
        assert_eq!(link.latest(), Some(()));
    }
}
