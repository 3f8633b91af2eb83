"""Reads a recorder's run directory back with the independent Python `mcap` package and checks it
against the manifest: channels, schemas, message counts, seqs, metadata and attachments.

    recording_check.py RUN_DIR FLOW_FILE [--model PATH] [--swapped PATH] [--episodes N]
    recording_check.py RUN_DIR FLOW_FILE --killed KILL_NS   # the recorder was SIGKILLed then

Prints one JSON summary line; exits non-zero (with the reason) when anything does not hold.
"""

import argparse
import hashlib
import json
import os
import sys

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Schema


def fail(message):
    print(f"recording_check: {message}", file=sys.stderr)
    sys.exit(1)


def check(condition, message):
    if not condition:
        fail(message)


def header_of(channel, data):
    message = json.loads(data)
    return message["header"]


def check_channel(channel, schema):
    kind = channel.metadata.get("hitl.type")
    check(kind, f"{channel.topic}: no hitl.type")
    check(channel.message_encoding == "json", f"{channel.topic}: encoding {channel.message_encoding}")
    check(schema.encoding == "jsonschema", f"{channel.topic}: schema encoding {schema.encoding}")
    expected = "foxglove.RawImage" if kind == "Image" else f"hitl.{kind}"
    if kind == "Image" and schema.name == "foxglove.CompressedImage":
        expected = schema.name
    check(schema.name == expected, f"{channel.topic}: schema {schema.name}, expected {expected}")
    json.loads(schema.data)  # a JSON Schema is JSON
    check(channel.topic == "/" + channel.metadata["hitl.input"], f"{channel.topic}: input name")


def read_closed(path, flow_text, model):
    """A finished file: its summary, every message, its metadata and attachments."""
    counts, seqs = {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        check(summary is not None, f"{path}: no summary (not closed?)")
        for schema, channel, message in reader.iter_messages():
            check_channel(channel, schema)
            name = channel.metadata["hitl.input"]
            header = header_of(channel, message.data)
            check(message.publish_time == header["stamp_ns"], f"{path}: publish time is not the stamp")
            counts[name] = counts.get(name, 0) + 1
            seqs.setdefault(name, []).append(header["seq"])
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        for name in ("hitl.file", "hitl.run", "hitl.params"):
            check(name in metadata, f"{path}: no {name} metadata (has {sorted(metadata)})")
        check(metadata["hitl.file"]["file"] == os.path.basename(path), f"{path}: hitl.file names another file")
        check("recorder" in metadata["hitl.params"], f"{path}: hitl.params lacks the recorder")
        attachments = {a.name: a.data for a in reader.iter_attachments()}
        check(attachments.get("dataflow.yaml") == flow_text, f"{path}: dataflow.yaml is not the flow file")
        if model:
            name, data = model
            check(attachments.get(name) == data, f"{path}: model {name} not attached (has {sorted(attachments)})")
    return counts, seqs


def read_killed(path):
    """A file whose writer died: every record up to where it stops."""
    counts, last_log_ns, schemas, channels = 0, 0, {}, {}
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    channel = channels[record.channel_id]
                    check_channel(channel, schemas[channel.schema_id])
                    header_of(channel, record.data)
                    counts += 1
                    last_log_ns = max(last_log_ns, record.log_time)
        except Exception as error:  # the truncated end: expected, it is where the file stops
            end = type(error).__name__
        else:
            end = "clean"
    return counts, last_log_ns, end


def check_swapped(run_dir, manifest, path):
    """A model loaded with `policy load` after episode 1 was saved: the last episode's file and
    every file after it carry it as `models/<id>.onnx`, the id being its sha256 prefix, and the
    manifest knows it."""
    with open(path, "rb") as f:
        data = f.read()
    model_id = hashlib.sha256(data).hexdigest()[:12]
    name = f"models/{model_id}.onnx"
    check(model_id in manifest["models"], f"the manifest lacks the swapped model {model_id}: {manifest['models']}")
    last_episode = max(i for i, e in enumerate(manifest["files"]) if e["role"] == "episode")
    for entry in manifest["files"][last_episode:]:
        with open(os.path.join(run_dir, entry["name"]), "rb") as f:
            reader = make_reader(f)
            attachments = {a.name: a for a in reader.iter_attachments()}
            check(name in attachments, f"{entry['name']}: swapped model {name} not attached (has {sorted(attachments)})")
            check(attachments[name].data == data, f"{entry['name']}: {name} differs from {path}")
            check(attachments[name].media_type == "application/x-onnx", f"{name}: media type")
            records = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/policy/model"])]
            for record in records:
                check(record["attachment"] == f"models/{record['model_id']}.onnx", f"{entry['name']}: {record}")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("run_dir")
    parser.add_argument("flow")
    parser.add_argument("--model")
    parser.add_argument("--swapped", help="a model hot-swapped in after the first episode was saved")
    parser.add_argument("--episodes", type=int, default=0)
    parser.add_argument("--killed", type=int)
    args = parser.parse_args()
    with open(args.flow, "rb") as f:
        flow_text = f.read()
    manifest_path = os.path.join(args.run_dir, "manifest.json")
    with open(manifest_path) as f:
        manifest = json.load(f)
    check(manifest["format"] == 1, "manifest format")

    if args.killed is not None:
        check(not manifest["complete"], "a killed recorder's manifest says complete")
        open_files = [f["name"] for f in manifest["files"] if not f["closed"]]
        check(open_files, "no file was open when the recorder was killed")
        summary = {}
        for entry in manifest["files"]:
            if entry["closed"] and entry["written"] is not None:
                counts, _ = read_closed(os.path.join(args.run_dir, entry["name"]), flow_text, None)
                written = {k: v for k, v in entry["written"].items() if v}
                check(counts == written, f"{entry['name']}: read {counts}, manifest says {written}")
                summary[entry["name"]] = {"messages": sum(counts.values()), "closed": True}
        for name in open_files:
            count, last_log_ns, end = read_killed(os.path.join(args.run_dir, name))
            check(count > 0, f"{name}: no message readable")
            missing_s = (args.killed - last_log_ns) / 1e9
            check(missing_s <= 1.5, f"{name}: the last {missing_s:.2f} s before the kill are missing")
            summary[name] = {"messages": count, "missing_s": round(missing_s, 3), "end": end}
        print(json.dumps({"killed": summary}))
        return

    check(manifest["complete"], "manifest not complete")
    model = None
    if args.model:
        with open(args.model, "rb") as f:
            model = (args.model, f.read())  # attached under the name the params give
    ended = [e for e in manifest["episodes"] if e["end"] == "ended"]
    check(len(ended) >= args.episodes, f"{len(ended)} episodes ended, expected {args.episodes}")
    for episode in ended:
        check(episode["saved"], f"episode {episode['id']} not saved")
        check(episode["ticks"] > 0, f"episode {episode['id']}: no control ticks")
        if episode["kind"] == "demonstration":
            check(episode["human_samples"] > 0, f"demonstration {episode['id']}: no human ticks")
        check(episode["duration_s"] > 0, f"episode {episode['id']}: no duration")
    all_seqs = {}
    for entry in manifest["files"]:
        path = os.path.join(args.run_dir, entry["name"])
        check(entry["closed"] and entry["error"] is None, f"{entry['name']}: {entry}")
        counts, seqs = read_closed(path, flow_text, model)
        written = {k: v for k, v in entry["written"].items() if v}
        check(counts == written, f"{entry['name']}: read {counts}, manifest says {written}")
        check(written == {k: v for k, v in entry["queued"].items() if v}, f"{entry['name']}: queued != written")
        for name, found in seqs.items():
            all_seqs.setdefault(name, []).extend(found)
    for name, stats in manifest["inputs"].items():
        found = all_seqs.get(name, [])
        check(len(found) == stats["received"] - stats["dropped"], f"{name}: {len(found)} in files, {stats}")
        check(len(set(found)) == len(found) or stats["restarts"] > 0, f"{name}: a seq recorded twice")
        if found and stats["restarts"] == 0:
            # Over the seqs the recorder saw, not the ones it wrote: a drop may be the very
            # first or last message, which then lies outside what the files hold.
            span = stats["last_seq"] - stats["first_seq"] + 1
            check(span - len(found) == stats["lost"] + stats["dropped"], f"{name}: gaps {span - len(found)} vs {stats}")
            check(min(found) >= stats["first_seq"] and max(found) <= stats["last_seq"], f"{name}: seqs outside first/last")
    if args.swapped:
        check_swapped(args.run_dir, manifest, args.swapped)
    print(json.dumps({
        "files": len(manifest["files"]),
        "episodes": len(ended),
        "messages": {k: v["received"] for k, v in manifest["inputs"].items()},
        "lost": {k: v["lost"] for k, v in manifest["inputs"].items() if v["lost"]},
        "dropped": {k: v["dropped"] for k, v in manifest["inputs"].items() if v["dropped"]},
    }))


if __name__ == "__main__":
    main()
