//! Gusts: a seeded random wind that pushes the vehicle over the ground, on top of what it is
//! commanded (the world's `gusts:`). Pure: `advance(dt)` gives the wind after `dt` more seconds.
//!
//! Gusts begin as a Poisson process (`rate_hz` onsets per second on average). Each blows from a
//! random horizontal direction, rises and falls smoothly over its duration (a sin² envelope, so
//! the wind never jumps), and peaks at a speed drawn from `peak_m_s`. Overlapping gusts add up,
//! but the wind never exceeds the largest peak the world allows. One generator per episode,
//! seeded from the sim's seed and the episode id: an episode's gusts are the same on every run,
//! whatever happened in the episodes before it, and a world without gusts draws nothing, so it
//! flies exactly as it did before gusts existed.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::world::Gusts;

/// At most this many gusts blow at once: a huge `rate_hz` cannot grow the list without bound.
pub const MAX_ACTIVE: usize = 8;
/// Keeps the gust generator's stream apart from the spawn's and the flight's.
const GUST_STREAM: u64 = 0x6775_7374;

/// One gust: when it began, how long it lasts, and its peak wind (world frame, m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Gust {
    onset_s: f64,
    duration_s: f64,
    peak: Vector3<f64>,
}

impl Gust {
    /// Its wind at `t_s`: zero outside its duration, sin² inside.
    fn wind(&self, t_s: f64) -> Vector3<f64> {
        let phase = (t_s - self.onset_s) / self.duration_s;
        if (0.0..=1.0).contains(&phase) {
            self.peak * (std::f64::consts::PI * phase).sin().powi(2)
        } else {
            Vector3::zeros()
        }
    }
}

/// The wind of one episode.
#[derive(Debug, Clone)]
pub struct Wind {
    params: Gusts,
    rng: ChaCha8Rng,
    /// Seconds since the episode began.
    t_s: f64,
    next_onset_s: f64,
    active: Vec<Gust>,
}

impl Wind {
    /// The wind of episode `episode` for `seed`: still, until the first gust.
    pub fn new(params: &Gusts, seed: u64, episode: u64) -> Wind {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ GUST_STREAM);
        rng.set_stream(episode);
        let mut wind = Wind {
            params: params.clone(),
            rng,
            t_s: 0.0,
            next_onset_s: f64::INFINITY,
            active: Vec::new(),
        };
        wind.next_onset_s = wind.wait();
        wind
    }

    /// Moves on by `dt_s` seconds (a NaN or negative step is no time) and gives the wind then:
    /// horizontal, finite, and no faster than the world's largest peak.
    pub fn advance(&mut self, dt_s: f64) -> Vector3<f64> {
        let dt_s = if dt_s.is_finite() { dt_s.max(0.0) } else { 0.0 };
        self.t_s += dt_s;
        // Bounded: however high the rate, a step begins at most MAX_ACTIVE gusts.
        for _ in 0..MAX_ACTIVE {
            if self.next_onset_s > self.t_s {
                break;
            }
            let gust = self.draw(self.next_onset_s);
            if self.active.len() < MAX_ACTIVE {
                self.active.push(gust);
            }
            self.next_onset_s += self.wait();
        }
        // A rate so high that the loop gave up: the next onsets are from now on.
        if self.next_onset_s <= self.t_s {
            self.next_onset_s = self.t_s + self.wait();
        }
        let t_s = self.t_s;
        self.active.retain(|g| t_s <= g.onset_s + g.duration_s);
        let wind: Vector3<f64> = self.active.iter().map(|g| g.wind(t_s)).sum();
        limit(wind, self.max_speed())
    }

    /// The fastest wind this model may give (m/s): the largest peak, 0 for nonsense.
    pub fn max_speed(&self) -> f64 {
        let [lo, hi] = self.params.peak_m_s;
        let fastest = lo.max(hi);
        if fastest.is_finite() && fastest > 0.0 {
            fastest
        } else {
            0.0
        }
    }

    /// Seconds until the next onset: exponential with mean 1/rate (never, without a rate).
    fn wait(&mut self) -> f64 {
        let rate = self.params.rate_hz;
        if !(rate.is_finite() && rate > 0.0) {
            return f64::INFINITY;
        }
        // 1 - u lies in (0, 1]: its logarithm is finite.
        let u: f64 = self.rng.random();
        -(1.0 - u).ln() / rate
    }

    fn draw(&mut self, onset_s: f64) -> Gust {
        let peak = between(&mut self.rng, self.params.peak_m_s);
        let duration_s = between(&mut self.rng, self.params.duration_s);
        let heading = self.rng.random_range(0.0..std::f64::consts::TAU);
        let speed = if peak.is_finite() { peak.max(0.0) } else { 0.0 };
        Gust {
            onset_s,
            // A gust without duration (or one that never ends) blows not at all.
            duration_s: if duration_s.is_finite() && duration_s > 0.0 {
                duration_s
            } else {
                0.0
            },
            peak: Vector3::new(heading.cos(), heading.sin(), 0.0) * speed,
        }
    }
}

/// Uniform in `[lo, hi]` (either order); `lo` when the range is a point or nonsense.
fn between(rng: &mut ChaCha8Rng, [lo, hi]: [f64; 2]) -> f64 {
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    if lo < hi && (hi - lo).is_finite() {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

/// `wind` no faster than `max_m_s`, and zero if it is not finite.
fn limit(wind: Vector3<f64>, max_m_s: f64) -> Vector3<f64> {
    let speed = wind.norm();
    if !speed.is_finite() {
        Vector3::zeros()
    } else if speed > max_m_s {
        wind * (max_m_s / speed)
    } else {
        wind
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn gusts(rate_hz: f64, peak_m_s: [f64; 2], duration_s: [f64; 2]) -> Gusts {
        Gusts {
            rate_hz,
            peak_m_s,
            duration_s,
        }
    }

    /// The wind over `seconds` at 200 Hz.
    fn blow(wind: &mut Wind, seconds: f64) -> Vec<Vector3<f64>> {
        (0..(seconds * 200.0) as usize)
            .map(|_| wind.advance(0.005))
            .collect()
    }

    #[test]
    fn the_same_seed_and_episode_blow_the_same_wind() {
        let g = gusts(0.5, [0.3, 0.8], [0.5, 1.5]);
        let a = blow(&mut Wind::new(&g, 7, 3), 30.0);
        assert_eq!(a, blow(&mut Wind::new(&g, 7, 3), 30.0));
        assert_ne!(a, blow(&mut Wind::new(&g, 7, 4), 30.0));
        assert_ne!(a, blow(&mut Wind::new(&g, 8, 3), 30.0));
    }

    #[test]
    fn gusts_come_at_about_their_rate_and_reach_their_peak() {
        let g = gusts(0.5, [0.6, 0.6], [1.0, 1.0]);
        let mut wind = Wind::new(&g, 1, 0);
        let mut onsets = std::collections::BTreeSet::new();
        let samples: Vec<_> = (0..80_000)
            .map(|_| {
                let w = wind.advance(0.005);
                onsets.extend(wind.active.iter().map(|g| g.onset_s.to_bits()));
                w
            })
            .collect();
        // 200 expected in 400 s; three standard deviations either side.
        assert!(
            (158..=242).contains(&onsets.len()),
            "{} gusts in 400 s",
            onsets.len()
        );
        let fastest = samples.iter().map(|w| w.norm()).fold(0.0, f64::max);
        assert!((0.59..=0.6 + 1e-12).contains(&fastest), "{fastest}");
        assert!(samples.iter().all(|w| w.z == 0.0));
    }

    #[test]
    fn the_wind_rises_smoothly() {
        let g = gusts(2.0, [1.0, 1.0], [0.5, 0.5]);
        let mut wind = Wind::new(&g, 2, 0);
        let mut before = wind.advance(0.005);
        for _ in 0..12_000 {
            let after = wind.advance(0.005);
            // sin² over 0.5 s changes by at most π·peak/duration·dt = 0.0315 m/s per 5 ms step,
            // per gust blowing (the cap on the sum only ever shortens a change).
            let bound = 0.0315 * (wind.active.len().max(1) as f64);
            assert!((after - before).norm() < bound, "{before} → {after}");
            before = after;
        }
    }

    #[test]
    fn no_rate_means_no_wind() {
        let g = gusts(0.0, [1.0, 2.0], [0.5, 1.0]);
        assert!(blow(&mut Wind::new(&g, 3, 0), 60.0)
            .iter()
            .all(|w| *w == Vector3::zeros()));
    }

    /// A param or a step: sane a third of the time.
    fn hostile() -> impl Strategy<Value = f64> {
        prop_oneof![4 => -5.0..5.0f64, 8 => hitl_testkit::hostile_f64()]
    }

    proptest! {
        /// Whatever the params (the world check refuses most of these) and the steps: the wind
        /// is finite, horizontal, and no faster than the largest peak.
        #[test]
        fn the_wind_is_bounded_and_finite_for_any_params(
            rate in hostile(), peak in [hostile(), hostile()], duration in [hostile(), hostile()],
            seed in any::<u64>(), episode in any::<u64>(),
            steps in prop::collection::vec(hostile(), 1..200),
        ) {
            let mut wind = Wind::new(&gusts(rate, peak, duration), seed, episode);
            let max = wind.max_speed();
            prop_assert!(max.is_finite() && max >= 0.0);
            for dt in steps {
                let w = wind.advance(dt);
                prop_assert!(w.iter().all(|c| c.is_finite()), "{w}");
                prop_assert!(w.norm() <= max * (1.0 + 1e-12), "{} > {max}", w.norm());
                prop_assert_eq!(w.z, 0.0);
                prop_assert!(wind.active.len() <= MAX_ACTIVE);
            }
        }
    }
}
