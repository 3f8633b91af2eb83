//! Allocator tuning for operators that move large messages.
//!
//! glibc serves every allocation above its mmap threshold (128 KiB at first) with a fresh
//! `mmap`, and gives it back on free. A 1 MB image decoded into a new buffer then page-faults
//! 256 fresh pages per message: measured on this project's VM at ~0.5 ms per MB, ten times the
//! copy itself (docs/benchmarks.md). Raising the thresholds makes large buffers come from the
//! heap and be reused from message to message. The cost: a process keeps the memory of its
//! largest burst instead of returning it to the system — the right trade for a long-running
//! operator with a steady stream.

use std::sync::Once;

/// Allocations up to this size are served from the reusable heap.
const MMAP_THRESHOLD_BYTES: i32 = 64 << 20;

/// Applies the tuning once per process. A no-op where the C library is not glibc.
pub(crate) fn tune_allocator() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        #[expect(unsafe_code, reason = "mallopt is glibc's own API for these settings")]
        // SAFETY: mallopt only changes allocator parameters; called before the node's threads
        // allocate heavily, and glibc serialises it internally.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES);
            libc::mallopt(
                libc::M_TRIM_THRESHOLD,
                MMAP_THRESHOLD_BYTES.saturating_mul(2),
            );
        }
    });
}
