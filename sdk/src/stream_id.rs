//! The id of an output's stream ([`hitl_schemas::Header::stream`]): drawn once per declared
//! output, so two runs of one operator (a restart) never share one.

use std::{
    hash::{BuildHasher, RandomState},
    io::Read,
};

/// A random, non-zero stream id (0 means "no stream"). Uniqueness is what matters, not
/// secrecy: a replayed message carries its stream id with it, and is told from a new one by
/// its seq and age, not by the id.
pub fn new_stream_id() -> u64 {
    let mut bytes = [0u8; 8];
    let read = std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut bytes));
    let id = if read.is_ok() {
        u64::from_ne_bytes(bytes)
    } else {
        // Without the kernel's generator: std's per-process random keys, with the time and
        // the process, hashed.
        RandomState::new().hash_one((crate::now_ns(), std::process::id()))
    };
    id.max(1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stream_ids_are_non_zero_and_differ() {
        let ids: std::collections::BTreeSet<u64> = (0..64).map(|_| new_stream_id()).collect();
        assert_eq!(ids.len(), 64);
        assert!(!ids.contains(&0));
    }
}
