//! A process's CPU time from /proc, as a share of one core: what each benchmark reports beside
//! its latencies.

use std::time::Duration;

/// The unit of /proc's CPU times: USER_HZ, 100 on every Linux (the kernel keeps it fixed for
/// its user-space ABI, whatever its own tick rate).
const USER_HZ: f64 = 100.0;

/// A process's user + system CPU time so far, in clock ticks; `None` once it is gone.
pub fn cpu_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name (which may hold spaces, so after its closing parenthesis).
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some(utime + stime)
}

/// The share of one core a process used between two readings.
pub fn share(before: Option<u64>, after: Option<u64>, elapsed: Duration) -> Option<f64> {
    let ticks = after?.checked_sub(before?)?;
    (!elapsed.is_zero()).then(|| ticks as f64 / USER_HZ / elapsed.as_secs_f64())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_uses_some_cpu_and_a_gone_one_none() {
        let me = std::process::id();
        assert!(cpu_ticks(me).is_some());
        assert!(cpu_ticks(u32::MAX).is_none());
        assert_eq!(share(Some(10), None, Duration::from_secs(1)), None);
        let half = share(Some(0), Some(50), Duration::from_secs(1)).unwrap();
        assert!((half - 0.5).abs() < 0.02, "{half}");
    }
}
