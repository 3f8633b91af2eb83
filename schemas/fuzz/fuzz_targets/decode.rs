//! Any bytes, decoded as every message type, whole and split in two the way a fragmented or
//! shared-memory payload arrives: an error is fine, a panic or a hang is a bug.
#![no_main]

use hitl_schemas::{ControlTick, Image, Tick, VehicleCommand};

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| {
    for entry in hitl_schemas::registry::all() {
        let _ = entry.decode_json(bytes);
    }
    let cut = bytes.first().map_or(0, |b| usize::from(*b)).min(bytes.len());
    let parts = [bytes::Bytes::copy_from_slice(&bytes[..cut]), bytes::Bytes::copy_from_slice(&bytes[cut..])];
    let _ = hitl_schemas::decode_parts::<Tick>(&parts);
    let _ = hitl_schemas::decode_parts::<Image>(&parts);
    let _ = hitl_schemas::decode_parts::<ControlTick>(&parts);
    let _ = hitl_schemas::decode_parts::<VehicleCommand>(&parts);
});
