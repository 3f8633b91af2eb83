//! The restart policy as a pure decision, so it can be tested without processes.

use std::time::Duration;

use crate::spec::{Restart, RestartPolicy};

/// Longest wait between restarts.
const MAX_BACKOFF: Duration = Duration::from_secs(5);

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Decision {
    /// Start it again after this wait.
    Restart(Duration),
    /// It ended successfully and stays ended.
    Finished,
    /// It failed and may not be restarted again.
    GiveUp,
}

/// How an operator's process ended, as far as restarting it goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    Success,
    Failure,
    /// It said a restart cannot mend its failure (`NodeError::EXIT_NO_RESTART`).
    Permanent,
}

impl Exit {
    pub fn of(status: &std::io::Result<std::process::ExitStatus>) -> Exit {
        match status.as_ref().ok().map(|s| (s.success(), s.code())) {
            Some((true, _)) => Exit::Success,
            Some((false, Some(code)))
                if code == i32::from(hitl_sdk::NodeError::EXIT_NO_RESTART) =>
            {
                Exit::Permanent
            }
            _ => Exit::Failure,
        }
    }
}

/// What to do after an operator exited having been restarted `restarts` times.
pub fn decide(restart: &Restart, exit: Exit, restarts: u32) -> Decision {
    let success = exit == Exit::Success;
    if exit == Exit::Permanent {
        return Decision::GiveUp;
    }
    let may_restart = match restart.policy {
        RestartPolicy::Never => false,
        RestartPolicy::OnFailure => !success,
        RestartPolicy::Always => true,
    };
    if !may_restart {
        return if success {
            Decision::Finished
        } else {
            Decision::GiveUp
        };
    }
    if restarts >= restart.max_restarts {
        return if success {
            Decision::Finished
        } else {
            Decision::GiveUp
        };
    }
    let factor = 1u64 << restarts.min(16);
    let wait = Duration::from_millis(restart.backoff_ms.saturating_mul(factor)).min(MAX_BACKOFF);
    Decision::Restart(wait)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(policy: RestartPolicy, max_restarts: u32) -> Restart {
        Restart {
            policy,
            max_restarts,
            backoff_ms: 100,
        }
    }

    #[test]
    fn on_failure_restarts_with_doubling_backoff_then_gives_up() {
        let r = policy(RestartPolicy::OnFailure, 3);
        assert_eq!(
            decide(&r, Exit::Failure, 0),
            Decision::Restart(Duration::from_millis(100))
        );
        assert_eq!(
            decide(&r, Exit::Failure, 1),
            Decision::Restart(Duration::from_millis(200))
        );
        assert_eq!(
            decide(&r, Exit::Failure, 2),
            Decision::Restart(Duration::from_millis(400))
        );
        assert_eq!(decide(&r, Exit::Failure, 3), Decision::GiveUp);
        assert_eq!(decide(&r, Exit::Success, 0), Decision::Finished);
    }

    #[test]
    fn never_gives_up_on_failure_and_backoff_is_capped() {
        assert_eq!(
            decide(&policy(RestartPolicy::Never, 3), Exit::Failure, 0),
            Decision::GiveUp
        );
        let r = Restart {
            policy: RestartPolicy::Always,
            max_restarts: 100,
            backoff_ms: 1000,
        };
        assert_eq!(
            decide(&r, Exit::Success, 10),
            Decision::Restart(MAX_BACKOFF)
        );
    }

    #[test]
    fn a_permanent_failure_is_never_restarted() {
        for policy in [RestartPolicy::OnFailure, RestartPolicy::Always] {
            let r = Restart {
                policy,
                max_restarts: 100,
                backoff_ms: 1,
            };
            assert_eq!(decide(&r, Exit::Permanent, 0), Decision::GiveUp);
        }
    }
}
