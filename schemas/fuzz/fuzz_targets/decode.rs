//! Any bytes, decoded as every message type: an error is fine, a panic or a hang is a bug.
#![no_main]

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| {
    for entry in hitl_schemas::registry::all() {
        let _ = entry.decode_json(bytes);
    }
});
