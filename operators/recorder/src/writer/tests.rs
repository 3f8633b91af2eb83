#![allow(clippy::unwrap_used, reason = "tests: a panic is a failure")]

use std::{path::Path, sync::mpsc};

use hitl_schemas::{Header, Image, ImageEncoding, Tick};

use super::*;

fn topic(input: &str, type_name: &str) -> Arc<Topic> {
    Arc::new(Topic {
        input: input.into(),
        topic: format!("/{input}"),
        type_name: type_name.into(),
        key: format!("hitl/f/{input}"),
        schema: Arc::new(b"{}".to_vec()),
    })
}

/// Runs the writer on `commands` in `dir`; what it reported and returned.
fn write(dir: &Path, commands: Vec<Command>) -> (Vec<Report>, Vec<Closed>) {
    let (tx, rx) = channel(16);
    let (reports_tx, reports) = mpsc::sync_channel(64);
    let shared = Arc::new(Shared::default());
    let extras = Extras {
        metadata: vec![(
            "hitl.run".into(),
            BTreeMap::from([("flow".into(), "f".into())]),
        )],
        attachments: vec![(
            "dataflow.yaml".into(),
            "application/yaml".into(),
            Arc::new(b"name: f".to_vec()),
        )],
    };
    let settings = Settings {
        dir: dir.into(),
        flush_every: Duration::from_millis(10),
        zstd_level: 3,
        extras: Arc::new(extras),
    };
    let thread = spawn(settings, rx, Arc::clone(&shared), move |r| {
        let _ = reports_tx.try_send(r);
    })
    .unwrap();
    for command in commands {
        if matches!(command, Command::Write { .. }) {
            shared.in_flight.fetch_add(1, Ordering::AcqRel);
        }
        tx.send(command).unwrap();
    }
    drop(tx);
    let closed = thread.join().unwrap();
    assert_eq!(shared.in_flight.load(Ordering::Acquire), 0);
    (reports.try_iter().collect(), closed)
}

fn tick(seq: u64) -> Command {
    Command::Write {
        topic: topic("ticker/tick", "Tick"),
        log_time: 10 + seq,
        publish_time: seq,
        body: Body::Json(Box::new(Tick {
            header: Header {
                seq,
                stamp_ns: seq,
                ..Default::default()
            },
            count: seq,
            ..Tick::default()
        })),
    }
}

fn open(file: &str) -> Command {
    Command::Open {
        file: file.into(),
        metadata: BTreeMap::from([("file".into(), file.into())]),
    }
}

#[test]
fn messages_images_metadata_and_attachments_read_back() {
    let dir = std::env::temp_dir().join(format!("recorder-writer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let image = Command::Write {
        topic: topic("sim/image", "Image"),
        log_time: 99,
        publish_time: 5,
        body: Body::Image(Image {
            header: Header {
                seq: 0,
                stamp_ns: 5,
                ..Default::default()
            },
            width: 2,
            height: 2,
            encoding: ImageEncoding::Mono8,
            data: vec![0u8, 1, 2, 3].into(),
            ..Image::default()
        }),
    };
    let mut commands = vec![open("a.mcap"), tick(0), image, tick(1)];
    commands.extend([
        Command::Close {
            file: "a.mcap".into(),
            ack: Some(3),
            busy: hitl_sdk::flow_time::busy(),
        },
        open("b.mcap"),
        tick(2),
    ]);
    let (_, closed) = write(&dir, commands);
    // `b.mcap` was still open when the writer ended: it is closed too, unacknowledged.
    let names: Vec<(&str, Option<u64>)> = closed.iter().map(|c| (c.file.as_str(), c.ack)).collect();
    assert_eq!(names, [("a.mcap", Some(3)), ("b.mcap", None)]);
    assert_eq!(
        closed[0].written,
        BTreeMap::from([("sim/image".into(), 1), ("ticker/tick".into(), 2)])
    );

    let bytes = std::fs::read(dir.join("a.mcap")).unwrap();
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let read: Vec<(String, String, u64, u64)> = messages
        .iter()
        .map(|m| {
            let schema = m.channel.schema.as_ref().unwrap();
            (
                m.channel.topic.clone(),
                schema.name.clone(),
                m.log_time,
                m.publish_time,
            )
        })
        .collect();
    assert_eq!(
        read,
        [
            ("/ticker/tick".into(), "hitl.Tick".into(), 10, 0),
            ("/sim/image".into(), "foxglove.RawImage".into(), 99, 5),
            ("/ticker/tick".into(), "hitl.Tick".into(), 11, 1),
        ]
    );
    assert_eq!(messages[0].channel.message_encoding, "json");
    assert_eq!(messages[0].channel.metadata["hitl.type"], "Tick");
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.attachment_indexes.len(), 1);
    assert_eq!(summary.metadata_indexes.len(), 2); // hitl.file and hitl.run
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_file_that_cannot_be_created_is_reported_and_never_acknowledged() {
    let dir = Path::new("/nonexistent/recorder");
    let (reports, closed) = write(
        dir,
        vec![
            open("a.mcap"),
            tick(0),
            Command::Close {
                file: "a.mcap".into(),
                ack: Some(1),
                busy: hitl_sdk::flow_time::busy(),
            },
        ],
    );
    assert!(
        matches!(&reports[0], Report::Failed(f) if f.path == dir.join("a.mcap") && f.disk),
        "{reports:?}"
    );
    assert!(closed[0].error.is_some());
    assert!(closed[0].written.is_empty());
}

fn model(seq: u64, id: &str, bytes: &[u8]) -> Command {
    Command::Write {
        topic: topic("policy/model", "ModelFile"),
        log_time: 10 + seq,
        publish_time: seq,
        body: Body::Model(hitl_schemas::ModelFile {
            header: Header {
                seq,
                stamp_ns: seq,
                ..Default::default()
            },
            model_id: id.into(),
            model_name: "m".into(),
            source: "hitl-flow policy load".into(),
            onnx: bytes.to_vec().into(),
        }),
    }
}

/// Attachment name → bytes of one file.
fn attachments(path: &Path) -> BTreeMap<String, Vec<u8>> {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    summary
        .attachment_indexes
        .iter()
        .map(|index| {
            let attachment = mcap::read::attachment(&bytes, index).unwrap();
            (attachment.name, attachment.data.into_owned())
        })
        .collect()
}

#[test]
fn a_model_that_takes_over_is_attached_to_its_file_and_every_later_one() {
    let dir = std::env::temp_dir().join(format!("recorder-models-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let close = |file: &str| Command::Close {
        file: file.into(),
        ack: None,
        busy: hitl_sdk::flow_time::busy(),
    };
    let commands = vec![
        open("a.mcap"),
        // The flow file's bytes: already attached as `dataflow.yaml`, so not again.
        model(0, "start", b"name: f"),
        close("a.mcap"),
        open("b.mcap"),
        model(1, "first", b"first model"),
        close("b.mcap"),
        open("c.mcap"),
        model(2, "second", b"second model"),
        close("c.mcap"),
        open("d.mcap"),
    ];
    write(&dir, commands);
    let names = |file: &str| -> Vec<String> { attachments(&dir.join(file)).into_keys().collect() };
    assert_eq!(names("a.mcap"), ["dataflow.yaml"]);
    assert_eq!(names("b.mcap"), ["dataflow.yaml", "models/first.onnx"]);
    // The first model flew in c until the second took over; d has only the second.
    assert_eq!(
        names("c.mcap"),
        ["dataflow.yaml", "models/first.onnx", "models/second.onnx"]
    );
    assert_eq!(names("d.mcap"), ["dataflow.yaml", "models/second.onnx"]);
    assert_eq!(
        attachments(&dir.join("d.mcap"))["models/second.onnx"],
        b"second model"
    );
    // The message itself is a small record naming its attachment, not the bytes.
    let bytes = std::fs::read(dir.join("c.mcap")).unwrap();
    let message = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .find(|m| m.channel.topic == "/policy/model")
        .unwrap();
    let record: serde_json::Value = serde_json::from_slice(&message.data).unwrap();
    assert_eq!(record["attachment"], "models/second.onnx");
    assert_eq!(record["bytes"], 12);
    std::fs::remove_dir_all(&dir).unwrap();
}
