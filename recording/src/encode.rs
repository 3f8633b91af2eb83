//! What a message becomes in a recording: JSON with its type's JSON Schema (from the schemas
//! registry), or — for images — Foxglove's `foxglove.RawImage` / `foxglove.CompressedImage`, so
//! Foxglove shows a recording as it is (it cannot decode CBOR). A model file becomes an MCAP
//! attachment (see [`model_attachment`]) and its message a small JSON record naming it. Runs on
//! the writer thread, not in the operator's loop.

use std::sync::Arc;

use hitl_schemas::{Blob, Chain, DecodeError, Header, Image, ImageEncoding, Message, ModelFile};
use serde::Serialize;

/// One recorded channel: an input of the recorder and the output it comes from.
#[derive(Debug)]
pub struct Topic {
    /// The recorder's input name (`operator/output` when wired by `"**"`).
    pub input: String,
    /// `/operator/output`: the MCAP topic.
    pub topic: String,
    pub type_name: String,
    /// The Zenoh key it was published on.
    pub key: String,
    /// `hitl.<Type>`'s JSON Schema (unused for images).
    pub schema: Arc<Vec<u8>>,
}

impl Topic {
    /// The channel of `key`, a `type_name` output, named `topic` (`/operator/output`): its
    /// JSON Schema looked up in the schemas registry (empty for a type it does not know).
    pub fn new(input: String, topic: String, key: String, type_name: String) -> Topic {
        let schema = hitl_schemas::registry::lookup(&type_name)
            .map(|entry| serde_json::to_vec(&entry.json_schema()).unwrap_or_default())
            .unwrap_or_default();
        Topic {
            input,
            topic,
            type_name,
            key,
            schema: Arc::new(schema),
        }
    }
}

/// A message on its way to the writer, still typed: encoding it is the writer's work.
pub enum Body {
    Json(Box<dyn ToJson>),
    Image(Image),
    /// A policy's model as it took over: attached, and recorded as a [`ModelRecord`].
    Model(ModelFile),
}

impl Body {
    /// A message received as its CBOR bytes, typed by its registry name: the body the recorder
    /// records for it (the live view encodes what it receives this way, so one Foxglove layout
    /// serves a live flow and its recordings). `None` for a type the registry does not know.
    pub fn from_cbor(type_name: &str, bytes: &[u8]) -> Option<Result<Body, DecodeError>> {
        use hitl_schemas::*;
        fn json<M: Message>(bytes: &[u8]) -> Result<Body, DecodeError> {
            decode::<M>(bytes).map(|message| Body::Json(Box::new(message)))
        }
        Some(match type_name {
            Image::TYPE_NAME => decode::<Image>(bytes).map(Body::Image),
            ModelFile::TYPE_NAME => decode::<ModelFile>(bytes).map(Body::Model),
            Tick::TYPE_NAME => json::<Tick>(bytes),
            Imu::TYPE_NAME => json::<Imu>(bytes),
            Pose::TYPE_NAME => json::<Pose>(bytes),
            Gaze::TYPE_NAME => json::<Gaze>(bytes),
            FilteredGaze::TYPE_NAME => json::<FilteredGaze>(bytes),
            VehicleState::TYPE_NAME => json::<VehicleState>(bytes),
            VehicleCommand::TYPE_NAME => json::<VehicleCommand>(bytes),
            TagDetections::TYPE_NAME => json::<TagDetections>(bytes),
            Features::TYPE_NAME => json::<Features>(bytes),
            PolicyAction::TYPE_NAME => json::<PolicyAction>(bytes),
            PolicyInfo::TYPE_NAME => json::<PolicyInfo>(bytes),
            HumanInput::TYPE_NAME => json::<HumanInput>(bytes),
            TaskStatus::TYPE_NAME => json::<TaskStatus>(bytes),
            EpisodeEvent::TYPE_NAME => json::<EpisodeEvent>(bytes),
            ControlTick::TYPE_NAME => json::<ControlTick>(bytes),
            _ => return None,
        })
    }
}

/// A message that serialises to JSON, type-erased.
pub trait ToJson: Send {
    fn to_json(&self) -> serde_json::Result<Vec<u8>>;
    fn seq(&self) -> u64;
}

impl<M: Message> ToJson for M {
    fn to_json(&self) -> serde_json::Result<Vec<u8>> {
        serde_json::to_vec(self)
    }

    fn seq(&self) -> u64 {
        self.header().seq
    }
}

/// An encoded message: its schema's name and JSON Schema, and its bytes.
pub struct Encoded<'a> {
    pub schema_name: String,
    pub schema: &'a [u8],
    pub data: Vec<u8>,
}

pub const RAW_IMAGE: &str = "foxglove.RawImage";
pub const COMPRESSED_IMAGE: &str = "foxglove.CompressedImage";

/// Foxglove's schemas, as JSON Schema (the fields Foxglove reads; extra fields are allowed).
const RAW_IMAGE_SCHEMA: &str = r#"{"title":"foxglove.RawImage","description":"A raw image (hitl Image; header and provenance chain kept beside Foxglove's fields)","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0}}},"frame_id":{"type":"string"},"width":{"type":"integer","minimum":0},"height":{"type":"integer","minimum":0},"encoding":{"type":"string"},"step":{"type":"integer","minimum":0},"data":{"type":"string","contentEncoding":"base64"}}}"#;
const COMPRESSED_IMAGE_SCHEMA: &str = r#"{"title":"foxglove.CompressedImage","description":"A compressed image (hitl Image; header and provenance chain kept beside Foxglove's fields)","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0}}},"frame_id":{"type":"string"},"format":{"type":"string"},"data":{"type":"string","contentEncoding":"base64"}}}"#;

/// What a recording's `/…/model` channel holds: the model's message without its bytes, which
/// are in the attachment it names.
const MODEL_RECORD_SCHEMA: &str = r#"{"title":"hitl.ModelFile","description":"A model that took over (hitl ModelFile); the ONNX file is the MCAP attachment `attachment`","type":"object","properties":{"header":{"type":"object","properties":{"seq":{"type":"integer","minimum":0},"stamp_ns":{"type":"integer","minimum":0}}},"model_id":{"type":"string"},"model_name":{"type":"string"},"source":{"type":"string"},"attachment":{"type":"string"},"bytes":{"type":"integer","minimum":0}}}"#;

#[derive(Serialize)]
struct ModelRecord<'a> {
    header: Header,
    model_id: &'a str,
    model_name: &'a str,
    source: &'a str,
    attachment: String,
    bytes: usize,
}

/// The attachment a model file becomes: its name in the recording and its bytes.
pub fn model_attachment(model: &ModelFile) -> (String, Blob) {
    (
        format!("models/{}.onnx", model.model_id),
        model.onnx.clone(),
    )
}

#[derive(Serialize)]
struct Timestamp {
    sec: u64,
    nsec: u64,
}

#[derive(Serialize)]
struct FoxgloveImage<'a> {
    timestamp: Timestamp,
    frame_id: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    width: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    height: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    encoding: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    step: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    format: Option<&'static str>,
    data: String,
    header: Header,
    chain: &'a Chain,
}

impl Body {
    /// The bytes to record; `frame_id` names the camera (the producing operator).
    pub fn encode<'a>(&self, topic: &'a Topic) -> serde_json::Result<Encoded<'a>> {
        let image = match self {
            Body::Json(message) => {
                return Ok(Encoded {
                    schema_name: format!("hitl.{}", topic.type_name),
                    schema: &topic.schema,
                    data: message.to_json()?,
                })
            }
            Body::Image(image) => image,
            Body::Model(model) => {
                let record = ModelRecord {
                    header: model.header,
                    model_id: &model.model_id,
                    model_name: &model.model_name,
                    source: &model.source,
                    attachment: model_attachment(model).0,
                    bytes: model.onnx.len(),
                };
                return Ok(Encoded {
                    schema_name: format!("hitl.{}", topic.type_name),
                    schema: MODEL_RECORD_SCHEMA.as_bytes(),
                    data: serde_json::to_vec(&record)?,
                });
            }
        };
        let frame_id = topic
            .topic
            .trim_start_matches('/')
            .split('/')
            .next()
            .unwrap_or("");
        let stamp = image.header.stamp_ns;
        let mut json = FoxgloveImage {
            timestamp: Timestamp {
                sec: stamp / 1_000_000_000,
                nsec: stamp % 1_000_000_000,
            },
            frame_id,
            width: None,
            height: None,
            encoding: None,
            step: None,
            format: None,
            data: base64(&image.data),
            header: image.header,
            chain: &image.chain,
        };
        let (schema_name, schema) = match image.encoding {
            ImageEncoding::Jpeg => {
                json.format = Some("jpeg");
                (COMPRESSED_IMAGE, COMPRESSED_IMAGE_SCHEMA)
            }
            raw => {
                let (encoding, channels) = match raw {
                    ImageEncoding::Rgb8 => ("rgb8", 3),
                    _ => ("mono8", 1),
                };
                json.width = Some(image.width);
                json.height = Some(image.height);
                json.encoding = Some(encoding);
                json.step = Some(u64::from(image.width).saturating_mul(channels));
                (RAW_IMAGE, RAW_IMAGE_SCHEMA)
            }
        };
        Ok(Encoded {
            schema_name: schema_name.into(),
            schema: schema.as_bytes(),
            data: serde_json::to_vec(&json)?,
        })
    }
}

/// Standard base64 with padding (RFC 4648), as JSON Schema's `contentEncoding: base64` means.
pub fn base64(bytes: &[u8]) -> String {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use super::*;

    #[test]
    fn base64_is_rfc_4648() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foobar", "Zm9vYmFy"),
        ];
        for (plain, encoded) in cases {
            assert_eq!(base64(plain.as_bytes()), encoded);
        }
    }

    #[test]
    fn every_registry_type_comes_from_cbor() {
        for name in hitl_schemas::registry::names() {
            assert!(Body::from_cbor(name, b"").is_some(), "{name}");
        }
        assert!(Body::from_cbor("NoSuchType", b"").is_none());
    }

    #[test]
    fn a_received_message_encodes_as_the_recorder_encodes_it() {
        let tick = hitl_schemas::ControlTick::default();
        let cbor = hitl_schemas::encode(&tick).unwrap();
        let topic = Topic::new(
            "arbiter/tick".into(),
            "/arbiter/tick".into(),
            "hitl/f/arbiter/tick".into(),
            "ControlTick".into(),
        );
        let received = Body::from_cbor("ControlTick", &cbor).unwrap().unwrap();
        let live = received.encode(&topic).unwrap();
        let recorded = Body::Json(Box::new(tick)).encode(&topic).unwrap();
        assert_eq!(live.data, recorded.data);
        assert_eq!(live.schema_name, "hitl.ControlTick");
        assert!(!topic.schema.is_empty());
    }

    #[test]
    fn an_image_becomes_a_foxglove_raw_image() {
        let topic = Topic {
            input: "sim/image".into(),
            topic: "/sim/image".into(),
            type_name: "Image".into(),
            key: "hitl/f/sim/image".into(),
            schema: Arc::default(),
        };
        let image = Image {
            header: Header {
                seq: 4,
                stamp_ns: 3_000_000_007,
                ..Default::default()
            },
            width: 2,
            height: 1,
            encoding: ImageEncoding::Rgb8,
            data: vec![1u8, 2, 3, 4, 5, 6].into(),
            ..Image::default()
        };
        let encoded = Body::Image(image).encode(&topic).unwrap();
        assert_eq!(encoded.schema_name, RAW_IMAGE);
        let json: serde_json::Value = serde_json::from_slice(&encoded.data).unwrap();
        assert_eq!(
            json["timestamp"],
            serde_json::json!({ "sec": 3, "nsec": 7 })
        );
        assert_eq!(
            (json["step"].as_u64(), json["encoding"].as_str()),
            (Some(6), Some("rgb8"))
        );
        assert_eq!(
            (json["frame_id"].as_str(), json["data"].as_str()),
            (Some("sim"), Some("AQIDBAUG"))
        );
        assert_eq!(json["header"]["seq"], 4);
        let schema: serde_json::Value = serde_json::from_slice(encoded.schema).unwrap();
        assert_eq!(schema["title"], RAW_IMAGE);
    }
}
