//! Scheduling of an operator's own threads. `up` starts a control-path operator
//! ([`crate::Operator::CONTROL_PATH`]) at real-time priority, which every thread it starts
//! inherits; a thread that computes for long (a renderer) gives it up, so it cannot starve the
//! machine and the rest of the process keeps reacting at once.

#![expect(
    unsafe_code,
    reason = "sched_setscheduler and sched_getscheduler are libc's own API"
)]

/// Runs the calling thread (only it) at normal priority from now on. Harmless when it already
/// does; an error only when the kernel refuses, which for lowering a priority it does not.
pub fn leave_real_time() -> std::io::Result<()> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: sched_setscheduler reads `param` only; pid 0 is the calling thread (Linux
    // schedules threads, not processes).
    let status = unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
    if status == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Whether the calling thread runs at real-time (FIFO) priority.
pub fn is_real_time() -> bool {
    // SAFETY: sched_getscheduler only reads the calling thread's policy.
    unsafe { libc::sched_getscheduler(0) == libc::SCHED_FIFO }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leaving_real_time_keeps_a_normal_thread_normal() {
        std::thread::Builder::new()
            .name("normal".into())
            .spawn(|| {
                leave_real_time().unwrap();
                assert!(!is_real_time());
            })
            .unwrap()
            .join()
            .unwrap();
    }
}
