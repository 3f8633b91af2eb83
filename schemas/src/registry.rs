//! From a type name to its codec and JSON Schema, for tools that meet messages of any type
//! (`hitl-flow check`, `topic echo`, the recorder).

use crate::{codec::decode_as, msg::*, DecodeError, Delivery, EncodeError, Message};

/// What the tools know about one message type.
#[derive(Debug, Clone, Copy)]
pub struct TypeEntry {
    pub name: &'static str,
    pub delivery: Delivery,
    decode_json: fn(&[u8]) -> Result<serde_json::Value, DecodeError>,
    encode_json: fn(serde_json::Value) -> Result<Vec<u8>, EncodeError>,
    json_schema: fn() -> serde_json::Value,
}

impl TypeEntry {
    /// Decodes a CBOR payload of this type into JSON (for printing and recording).
    pub fn decode_json(&self, bytes: &[u8]) -> Result<serde_json::Value, DecodeError> {
        (self.decode_json)(bytes)
    }

    /// Encodes this type's JSON form as the CBOR payload an output would send (`topic pub`);
    /// JSON that is not a message of this type is an error naming the field.
    pub fn encode_json(&self, json: serde_json::Value) -> Result<Vec<u8>, EncodeError> {
        (self.encode_json)(json)
    }

    /// The JSON Schema (draft 2020-12) of this type's JSON form.
    pub fn json_schema(&self) -> serde_json::Value {
        (self.json_schema)()
    }
}

fn entry<M: Message>() -> TypeEntry {
    TypeEntry {
        name: M::TYPE_NAME,
        delivery: M::DELIVERY,
        decode_json: |bytes| {
            let message: M = decode_as(M::TYPE_NAME, bytes)?;
            serde_json::to_value(&message).map_err(|e| DecodeError {
                type_name: M::TYPE_NAME,
                len: bytes.len(),
                reason: e.to_string(),
            })
        },
        encode_json: |json| {
            let message: M = serde_json::from_value(json).map_err(|e| EncodeError {
                type_name: M::TYPE_NAME,
                reason: e.to_string(),
            })?;
            crate::encode(&message)
        },
        json_schema: || serde_json::to_value(schemars::schema_for!(M)).unwrap_or_default(),
    }
}

/// Every message type, in catalogue order.
pub fn all() -> &'static [TypeEntry] {
    // Built once: `topic echo` and the recorder look a type up for every message.
    static ALL: std::sync::OnceLock<Vec<TypeEntry>> = std::sync::OnceLock::new();
    ALL.get_or_init(catalogue)
}

fn catalogue() -> Vec<TypeEntry> {
    vec![
        entry::<Tick>(),
        entry::<Image>(),
        entry::<Imu>(),
        entry::<Pose>(),
        entry::<Gaze>(),
        entry::<FilteredGaze>(),
        entry::<VehicleState>(),
        entry::<VehicleCommand>(),
        entry::<TagDetections>(),
        entry::<Features>(),
        entry::<PolicyAction>(),
        entry::<PolicyInfo>(),
        entry::<ModelFile>(),
        entry::<HumanInput>(),
        entry::<TaskStatus>(),
        entry::<EpisodeEvent>(),
        entry::<ControlTick>(),
    ]
}

/// The entry for `name`, if it is a known type.
pub fn lookup(name: &str) -> Option<TypeEntry> {
    all().iter().find(|entry| entry.name == name).copied()
}

/// All type names, for error hints.
pub fn names() -> Vec<&'static str> {
    all().iter().map(|entry| entry.name).collect()
}
