use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// Flow time in nanoseconds since the Unix epoch: the unit of every `stamp_ns`. In a
/// `clock: wall` flow (the default) the wall clock (CLOCK_REALTIME), comparable across machines
/// whose clocks are synchronised; in a `clock: sim` flow the simulator's time (see
/// `flow_time`), the same in every operator.
pub fn now_ns() -> u64 {
    match crate::flow_time::get() {
        Some(flow) => flow.now_ns(),
        None => wall_ns(),
    }
}

/// The monotonic instant of flow time now: `Instant::now()` in wall time, the simulator's time
/// in a `clock: sim` flow. What every deadline, age and timeout of the flow counts from.
pub fn now() -> Instant {
    match crate::flow_time::get() {
        Some(flow) => flow.instant_of(flow.now_ns()),
        None => Instant::now(),
    }
}

/// The wall clock in nanoseconds since the Unix epoch, whatever the flow's clock: for what is
/// about the machine, not the flow (when a file was written, how long a computation took).
pub fn wall_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// A fixed-rate loop timer on the monotonic clock that does not drift: each tick is scheduled
/// from the previous deadline, not from when the caller woke up. A late caller skips missed
/// ticks rather than bursting to catch up.
#[derive(Debug)]
pub struct Rate {
    period: Duration,
    next: Instant,
}

impl Rate {
    /// A rate of `hz` ticks per second; `hz` must be positive and finite.
    pub fn new(hz: f64) -> Option<Self> {
        let period = Duration::try_from_secs_f64(1.0 / hz).ok()?;
        (!period.is_zero()).then(|| Rate {
            period,
            next: Instant::now(),
        })
    }

    pub fn period(&self) -> Duration {
        self.period
    }

    /// Sleeps until the next tick. Returns the number of ticks that were missed (0 when on time).
    pub fn sleep(&mut self) -> u64 {
        self.next += self.period;
        let now = Instant::now();
        if self.next > now {
            std::thread::sleep(self.next - now);
            return 0;
        }
        let behind = now - self.next;
        let missed = (behind.as_nanos() / self.period.as_nanos().max(1)) as u64;
        self.next += self.period * u32::try_from(missed).unwrap_or(u32::MAX);
        missed
    }
}
