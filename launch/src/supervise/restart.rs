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

/// What to do after an operator exited (`success`) having been restarted `restarts` times.
pub fn decide(restart: &Restart, success: bool, restarts: u32) -> Decision {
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
            decide(&r, false, 0),
            Decision::Restart(Duration::from_millis(100))
        );
        assert_eq!(
            decide(&r, false, 1),
            Decision::Restart(Duration::from_millis(200))
        );
        assert_eq!(
            decide(&r, false, 2),
            Decision::Restart(Duration::from_millis(400))
        );
        assert_eq!(decide(&r, false, 3), Decision::GiveUp);
        assert_eq!(decide(&r, true, 0), Decision::Finished);
    }

    #[test]
    fn never_gives_up_on_failure_and_backoff_is_capped() {
        assert_eq!(
            decide(&policy(RestartPolicy::Never, 3), false, 0),
            Decision::GiveUp
        );
        let r = Restart {
            policy: RestartPolicy::Always,
            max_restarts: 100,
            backoff_ms: 1000,
        };
        assert_eq!(decide(&r, true, 10), Decision::Restart(MAX_BACKOFF));
    }
}
