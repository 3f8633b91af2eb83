//! Reading the log files `hitl-flow` writes (`2026-12-15T03:48:13.182Z text` per line) for
//! when something happened, as the process itself stamped it.

use std::{
    path::Path,
    time::{Duration, Instant, SystemTime},
};

/// A log file line's time stamp.
pub fn stamped(line: &str) -> Option<SystemTime> {
    humantime::parse_rfc3339(line.split_once(' ')?.0).ok()
}

/// Waits for a line containing `needle` in `file` (a log file being written) stamped at or
/// after `since`; returns its stamp. Panics with the file's text on timeout.
pub fn wait_in_file(file: &Path, needle: &str, since: SystemTime, timeout: Duration) -> SystemTime {
    let deadline = Instant::now() + timeout;
    loop {
        let text = std::fs::read_to_string(file).unwrap_or_default();
        let found = text
            .lines()
            .filter(|l| l.contains(needle))
            .filter_map(stamped)
            .find(|stamp| *stamp >= since);
        if let Some(stamp) = found {
            return stamp;
        }
        assert!(
            Instant::now() < deadline,
            "no line containing {needle:?} stamped at or after {} in {} within {timeout:?}:\n{text}",
            humantime::format_rfc3339_millis(since),
            file.display()
        );
        // Polling a file another process appends to, not timing the flow.
        std::thread::sleep(Duration::from_millis(50));
    }
}
