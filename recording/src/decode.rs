//! A recorded message back into its type: structured messages are serde's own JSON form of the
//! type; images are Foxglove's `RawImage` / `CompressedImage` JSON (base64 pixels, the `header`
//! and provenance chain kept beside); a `ModelFile` is a small record naming its attachment. Whatever a
//! file holds, decoding returns an error naming what is wrong — never a panic.

use std::collections::HashMap;

use base64::Engine;
use hitl_schemas::*;
use serde::Deserialize;

/// Why one recorded message cannot be replayed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct BadMessage(pub String);

/// A file's attachments by name (`models/<id>.onnx`).
pub type Attachments = HashMap<String, Vec<u8>>;

/// A message type as a recording holds it.
pub trait Recorded: Message + Clone {
    /// Moves the message's other wall-clock times (beside its stamp) to the replay's clock:
    /// those of its provenance chain (0, "did not happen", stays 0).
    fn shift_times(&mut self, shift: &dyn Fn(u64) -> u64) {
        if let Some(chain) = self.chain_mut() {
            let moved = |t: u64| if t == 0 { 0 } else { shift(t) };
            chain.origin_ns = moved(chain.origin_ns);
            for hop in &mut chain.hops {
                hop.received_ns = moved(hop.received_ns);
                hop.sent_ns = moved(hop.sent_ns);
            }
        }
    }

    fn from_recorded(data: &[u8], attachments: &Attachments) -> Result<Self, BadMessage> {
        let _ = attachments;
        within(data, Self::MAX_BYTES)?;
        serde_json::from_slice(data)
            .map_err(|e| BadMessage(format!("not a {}: {e}", Self::TYPE_NAME)))
    }
}

/// The recorded JSON of a message may be a few times its wire size (numbers as text, base64),
/// never more: a bigger one is refused unread.
fn within(data: &[u8], max_bytes: usize) -> Result<(), BadMessage> {
    let limit = max_bytes.saturating_mul(4).saturating_add(1 << 16);
    if data.len() > limit {
        return Err(BadMessage(format!(
            "{} bytes of JSON, more than the {limit} allowed",
            data.len()
        )));
    }
    Ok(())
}

macro_rules! json_types {
    ($($ty:ident),*) => { $(impl Recorded for $ty {})* };
}
json_types!(
    Tick,
    Imu,
    Pose,
    Gaze,
    FilteredGaze,
    VehicleState,
    VehicleCommand,
    TagDetections,
    Features,
    PolicyAction,
    PolicyInfo,
    HumanInput,
    TaskStatus,
    EpisodeEvent,
    ControlTick
);

/// Something done with a message type chosen by name ([`with_type`]).
pub trait Visit {
    type Out;
    fn visit<M: Recorded>(self) -> Self::Out;
}

/// Calls `visit` with the type named `type_name`; `None` for a name no type has.
pub fn with_type<V: Visit>(type_name: &str, visit: V) -> Option<V::Out> {
    Some(match type_name {
        "Tick" => visit.visit::<Tick>(),
        "Image" => visit.visit::<Image>(),
        "Imu" => visit.visit::<Imu>(),
        "Pose" => visit.visit::<Pose>(),
        "Gaze" => visit.visit::<Gaze>(),
        "FilteredGaze" => visit.visit::<FilteredGaze>(),
        "VehicleState" => visit.visit::<VehicleState>(),
        "VehicleCommand" => visit.visit::<VehicleCommand>(),
        "TagDetections" => visit.visit::<TagDetections>(),
        "Features" => visit.visit::<Features>(),
        "PolicyAction" => visit.visit::<PolicyAction>(),
        "PolicyInfo" => visit.visit::<PolicyInfo>(),
        "ModelFile" => visit.visit::<ModelFile>(),
        "HumanInput" => visit.visit::<HumanInput>(),
        "TaskStatus" => visit.visit::<TaskStatus>(),
        "EpisodeEvent" => visit.visit::<EpisodeEvent>(),
        "ControlTick" => visit.visit::<ControlTick>(),
        _ => return None,
    })
}

#[derive(Deserialize)]
struct FoxgloveImage {
    #[serde(default)]
    width: u32,
    #[serde(default)]
    height: u32,
    /// `mono8` / `rgb8` (RawImage).
    #[serde(default)]
    encoding: Option<String>,
    /// `jpeg` (CompressedImage).
    #[serde(default)]
    format: Option<String>,
    data: String,
    header: Header,
    /// Absent in recordings made before chains (which kept a `sent_ns` instead, ignored now).
    #[serde(default)]
    chain: Chain,
}

impl Recorded for Image {
    fn from_recorded(data: &[u8], _: &Attachments) -> Result<Self, BadMessage> {
        within(data, Self::MAX_BYTES)?;
        let json: FoxgloveImage = serde_json::from_slice(data)
            .map_err(|e| BadMessage(format!("not a Foxglove image: {e}")))?;
        let (encoding, channels) = match (json.encoding.as_deref(), json.format.as_deref()) {
            (Some("mono8"), _) => (ImageEncoding::Mono8, Some(1u64)),
            (Some("rgb8"), _) => (ImageEncoding::Rgb8, Some(3)),
            (None, Some("jpeg")) => (ImageEncoding::Jpeg, None),
            (encoding, format) => {
                return Err(BadMessage(format!(
                    "image encoding {encoding:?} / format {format:?}: only mono8, rgb8 and jpeg are replayed"
                )))
            }
        };
        let pixels = base64::engine::general_purpose::STANDARD
            .decode(json.data.as_bytes())
            .map_err(|e| BadMessage(format!("image data is not base64: {e}")))?;
        if let Some(channels) = channels {
            let expected = u64::from(json.width)
                .checked_mul(u64::from(json.height))
                .and_then(|n| n.checked_mul(channels));
            if expected != Some(pixels.len() as u64) {
                return Err(BadMessage(format!(
                    "a {}x{} image has {} bytes of pixels, not {}",
                    json.width,
                    json.height,
                    pixels.len(),
                    u64::from(json.width)
                        .saturating_mul(u64::from(json.height))
                        .saturating_mul(channels)
                )));
            }
        }
        Ok(Image {
            header: json.header,
            width: json.width,
            height: json.height,
            encoding,
            data: pixels.into(),
            chain: json.chain,
        })
    }
}

/// What the recording keeps of a model: the message without its bytes, which are the
/// attachment it names.
#[derive(Deserialize)]
struct ModelRecord {
    header: Header,
    model_id: String,
    model_name: String,
    source: String,
    attachment: String,
    bytes: u64,
}

impl Recorded for ModelFile {
    fn from_recorded(data: &[u8], attachments: &Attachments) -> Result<Self, BadMessage> {
        within(data, 1 << 20)?;
        let record: ModelRecord = serde_json::from_slice(data)
            .map_err(|e| BadMessage(format!("not a model record: {e}")))?;
        let onnx = attachments.get(&record.attachment).ok_or_else(|| {
            BadMessage(format!(
                "the model record names attachment {}, which the file lacks",
                record.attachment
            ))
        })?;
        if onnx.len() as u64 != record.bytes {
            return Err(BadMessage(format!(
                "attachment {} has {} bytes, the record says {}",
                record.attachment,
                onnx.len(),
                record.bytes
            )));
        }
        Ok(ModelFile {
            header: record.header,
            model_id: record.model_id,
            model_name: record.model_name,
            source: record.source,
            onnx: onnx.clone().into(),
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

    use proptest::prelude::*;

    use super::*;

    /// Decodes `data` as the type named, discarding the message.
    struct Try<'a>(&'a [u8], &'a Attachments);
    impl Visit for Try<'_> {
        type Out = Result<(), BadMessage>;
        fn visit<M: Recorded>(self) -> Self::Out {
            M::from_recorded(self.0, self.1).map(drop)
        }
    }

    #[test]
    fn every_registry_type_is_replayable() {
        for name in hitl_schemas::registry::names() {
            assert!(
                with_type(name, Try(b"{}", &Attachments::new())).is_some(),
                "{name}"
            );
        }
    }

    #[test]
    fn a_recorded_raw_image_decodes_to_its_pixels_and_a_bad_one_is_named() {
        let json = br#"{"timestamp":{"sec":3,"nsec":7},"frame_id":"sim","width":2,"height":1,"encoding":"rgb8","step":6,"data":"AQIDBAUG","header":{"seq":4,"stamp_ns":3000000007},"sent_ns":9}"#;
        let image = Image::from_recorded(json, &Attachments::new()).unwrap();
        assert_eq!(
            (image.width, image.height, image.encoding),
            (2, 1, ImageEncoding::Rgb8)
        );
        assert_eq!(&image.data[..], &[1, 2, 3, 4, 5, 6]);
        assert_eq!(image.header.stamp_ns, 3_000_000_007);
        assert_eq!(
            image.chain,
            Chain::default(),
            "a recording from before chains"
        );
        let wrong_shape = br#"{"width":3,"height":1,"encoding":"rgb8","data":"AQIDBAUG","header":{"seq":0,"stamp_ns":1}}"#;
        let error = Image::from_recorded(wrong_shape, &Attachments::new()).unwrap_err();
        assert!(error.0.contains("3x1 image has 6 bytes"), "{error}");
        let not_base64 = br#"{"width":1,"height":1,"encoding":"mono8","data":"!!","header":{"seq":0,"stamp_ns":1}}"#;
        assert!(Image::from_recorded(not_base64, &Attachments::new())
            .unwrap_err()
            .0
            .contains("base64"));
        let huge = br#"{"width":4294967295,"height":4294967295,"encoding":"rgb8","data":"AA==","header":{"seq":0,"stamp_ns":1}}"#;
        assert!(Image::from_recorded(huge, &Attachments::new()).is_err());
    }

    #[test]
    fn a_replay_moves_a_chain_to_its_clock_and_leaves_what_did_not_happen_at_zero() {
        let mut features = Features {
            chain: Chain::starting(100).extended(Hop {
                operator: "apriltag".into(),
                seq: 3,
                received_ns: 0,
                sent_ns: 150,
            }),
            ..Features::default()
        };
        features.shift_times(&|t| t + 1_000);
        let hop = &features.chain.hops[0];
        assert_eq!(
            (features.chain.origin_ns, hop.received_ns, hop.sent_ns),
            (1_100, 0, 1_150)
        );
    }

    #[test]
    fn a_model_record_takes_its_bytes_from_the_attachment_it_names() {
        let record = br#"{"header":{"seq":0,"stamp_ns":5},"model_id":"abc","model_name":"m","source":"x.onnx","attachment":"models/abc.onnx","bytes":3}"#;
        let mut attachments = Attachments::new();
        assert!(ModelFile::from_recorded(record, &attachments)
            .unwrap_err()
            .0
            .contains("lacks"));
        attachments.insert("models/abc.onnx".into(), vec![1, 2, 3]);
        let model = ModelFile::from_recorded(record, &attachments).unwrap();
        assert_eq!(
            (model.model_id.as_str(), &model.onnx[..]),
            ("abc", &[1u8, 2, 3][..])
        );
    }

    fn json_value() -> impl Strategy<Value = serde_json::Value> {
        let leaf = prop_oneof![
            Just(serde_json::Value::Null),
            any::<bool>().prop_map(serde_json::Value::from),
            any::<i64>().prop_map(serde_json::Value::from),
            any::<u64>().prop_map(serde_json::Value::from),
            (-1e300f64..1e300).prop_map(serde_json::Value::from),
            "[a-zA-Z0-9+/=_ ]{0,12}".prop_map(serde_json::Value::from),
        ];
        leaf.prop_recursive(4, 48, 6, |inner| {
            let keys = prop_oneof![
                Just("header".to_owned()),
                Just("seq".to_owned()),
                Just("stamp_ns".to_owned()),
                Just("width".to_owned()),
                Just("height".to_owned()),
                Just("encoding".to_owned()),
                Just("data".to_owned()),
                Just("format".to_owned()),
                Just("attachment".to_owned()),
                Just("bytes".to_owned()),
                "[a-z_]{1,8}",
            ];
            prop_oneof![
                proptest::collection::vec(inner.clone(), 0..6).prop_map(serde_json::Value::from),
                proptest::collection::btree_map(keys, inner, 0..8)
                    .prop_map(|m| serde_json::Value::Object(m.into_iter().collect())),
            ]
        })
    }

    proptest! {
        /// Whatever JSON a file holds, decoding it as any type returns, never panics.
        #[test]
        fn decoding_arbitrary_json_as_any_type_never_panics(value in json_value()) {
            let data = serde_json::to_vec(&value).unwrap();
            let mut attachments = Attachments::new();
            attachments.insert("models/a.onnx".into(), vec![0; 4]);
            for name in hitl_schemas::registry::names() {
                let _ = with_type(name, Try(&data, &attachments));
            }
        }
    }
}
