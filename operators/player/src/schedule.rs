//! When each message goes out and with which stamp — pure arithmetic, property-tested.
//!
//! Files play back to back; inside a file, messages keep their recorded log-time offsets
//! divided by the speed. A stamp moves with its message, so a receiver that judges freshness by
//! stamp (the arbiter) sees live data: `new = start + file_start + (stamp − file_first_log) / speed`.

/// Where each file starts on the replay's clock (ns after the replay's start), given each
/// file's span in log time (first, last message); a file without messages takes no time.
pub fn file_starts(spans: &[Option<(u64, u64)>], speed: f64) -> Vec<u64> {
    let mut starts = Vec::with_capacity(spans.len());
    let mut at: u64 = 0;
    for span in spans {
        starts.push(at);
        if let Some((first, last)) = span {
            at = at.saturating_add(scaled(last.saturating_sub(*first), speed));
        }
    }
    starts
}

/// `ns / speed`, saturating; speed is in (0, 100] (checked with the params).
pub fn scaled(ns: u64, speed: f64) -> u64 {
    let value = ns as f64 / speed;
    if value.is_finite() && value >= 0.0 {
        // `as` saturates at u64::MAX for a value beyond it.
        value as u64
    } else {
        u64::MAX
    }
}

/// When a message logged at `log_time` goes out, in ns after the replay's start.
pub fn send_at(log_time: u64, file_first_log: u64, file_start: u64, speed: f64) -> u64 {
    file_start.saturating_add(scaled(log_time.saturating_sub(file_first_log), speed))
}

/// A recorded stamp moved to the replay's clock: `replay_start_ns` (wall clock at the replay's
/// start) plus where its file starts plus its offset from the file's first log time, scaled.
/// A stamp before that log time (it was stamped before the recorder received it, as every
/// stamp is) stays before it by its scaled difference. Never 0 (the SDK would read 0 as unset)
/// and never wraps.
pub fn shift_stamp(
    stamp: u64,
    file_first_log: u64,
    file_start: u64,
    speed: f64,
    replay_start_ns: u64,
) -> u64 {
    let base = replay_start_ns.saturating_add(file_start);
    let shifted = if stamp >= file_first_log {
        base.saturating_add(scaled(stamp - file_first_log, speed))
    } else {
        base.saturating_sub(scaled(file_first_log - stamp, speed))
    };
    shifted.max(1)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use proptest::prelude::*;

    use super::*;

    #[test]
    fn files_play_back_to_back_at_speed() {
        let spans = [Some((1_000, 3_000)), None, Some((10_000, 10_500))];
        assert_eq!(file_starts(&spans, 1.0), [0, 2_000, 2_000]);
        assert_eq!(file_starts(&spans, 2.0), [0, 1_000, 1_000]);
        assert_eq!(send_at(10_500, 10_000, 1_000, 2.0), 1_250);
    }

    #[test]
    fn a_stamp_keeps_its_distance_to_its_log_time_scaled() {
        // Stamped 4 ms before the file's first message was logged, replayed at 2x.
        assert_eq!(shift_stamp(96, 100, 0, 2.0, 1_000), 998);
        assert_eq!(shift_stamp(110, 100, 50, 1.0, 1_000), 1_060);
        assert_eq!(shift_stamp(0, u64::MAX, 0, 0.5, 5), 1);
    }

    proptest! {
        /// Messages leave in log-time order, never before the replay starts, never wrapping;
        /// and a stamp moves by exactly as much as its message (to within rounding).
        #[test]
        fn the_schedule_keeps_order_and_the_stamp_moves_with_its_message(
            base in 0u64..u64::MAX / 2,
            // Offsets within a file: up to about three hours of recording.
            mut offsets in proptest::collection::vec(0u64..10_000_000_000_000, 1..50),
            lag in 0u64..1_000_000_000,
            speed in 0.01f64..=100.0,
            start in 0u64..u64::MAX / 4,
        ) {
            offsets.sort_unstable();
            let logs: Vec<u64> = offsets.iter().map(|o| base + o).collect();
            let first = logs[0];
            let last = *logs.last().unwrap();
            let starts = file_starts(&[Some((first, last)), Some((first, last))], speed);
            prop_assert!(starts[1] >= starts[0]);
            let mut previous = 0;
            for &log in &logs {
                let at = send_at(log, first, starts[1], speed);
                prop_assert!(at >= previous && at >= starts[1]);
                previous = at;
                let stamp = log.saturating_sub(lag);
                let shifted = shift_stamp(stamp, first, starts[1], speed, start);
                let sent = start.saturating_add(at);
                prop_assert!(shifted >= 1 && shifted <= sent);
                // Its distance behind the send time is the recorded lag, scaled (±2 ns rounding).
                let behind = sent - shifted;
                let expected = scaled(log - stamp, speed);
                prop_assert!(behind.abs_diff(expected) <= 2 || shifted == 1, "{behind} vs {expected}");
            }
        }

        #[test]
        fn absurd_spans_and_speeds_never_panic(
            spans in proptest::collection::vec(proptest::option::of((any::<u64>(), any::<u64>())), 0..20),
            speed in prop_oneof![Just(f64::MIN_POSITIVE), 0.001f64..=100.0],
            stamp in any::<u64>(), first in any::<u64>(), start in any::<u64>(),
        ) {
            let starts = file_starts(&spans, speed);
            prop_assert_eq!(starts.len(), spans.len());
            let _ = shift_stamp(stamp, first, starts.last().copied().unwrap_or(0), speed, start);
        }
    }
}
