"""Checks a replayed run against the run it replays, both read with the independent Python
`mcap` package: every image the original recorded arrived in the replay, in order, with the same
pixels; and the detector re-run on the replayed images found what it found the first time,
frame by frame (same tag ids, corners and features).

    replay_check.py ORIGINAL_RUN_DIR REPLAY_RUN_DIR

Prints one JSON summary line; exits non-zero (with the reason) when anything does not hold.
"""

import json
import os
import sys

from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message


def fail(message):
    print(f"replay_check: {message}", file=sys.stderr)
    sys.exit(1)


def messages(run, topic):
    """The run's messages on `topic` as JSON, in the manifest's file order and log-time order."""
    with open(os.path.join(run, "manifest.json")) as f:
        manifest = json.load(f)
    out = []
    for entry in manifest["files"]:
        path = os.path.join(run, entry["name"])
        if not os.path.exists(path):
            continue
        channels, found = {}, []
        with open(path, "rb") as f:
            for record in StreamReader(f).records:
                if isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Message) and channels.get(record.channel_id) == topic:
                    found.append((record.log_time, json.loads(record.data)))
        out.extend(m for _, m in sorted(found, key=lambda x: x[0]))
    return out


def main():
    original, replay = sys.argv[1], sys.argv[2]
    images = messages(original, "/sim/image")
    replayed = messages(replay, "/sim/image")
    if not images:
        fail(f"{original}: no /sim/image recorded")
    if len(replayed) != len(images):
        fail(f"{len(images)} images recorded, {len(replayed)} arrived in the replay")
    for k, (a, b) in enumerate(zip(images, replayed)):
        if a["data"] != b["data"] or (a.get("width"), a.get("height")) != (b.get("width"), b.get("height")):
            fail(f"image {k}: the replayed pixels differ from the recorded ones")
    # Replayed image k (the player's seq) is recorded image k (the sim's seq).
    to_original = {b["header"]["seq"]: a["header"]["seq"] for a, b in zip(images, replayed)}

    def by_image(run, topic, key):
        return {m[key]: m for m in messages(run, topic)}

    first = by_image(original, "/apriltag/detections", "image_seq")
    again = by_image(replay, "/apriltag/detections", "image_seq")
    first_features = by_image(original, "/apriltag/features", "source_seq")
    again_features = by_image(replay, "/apriltag/features", "source_seq")
    matched, seen_tag = 0, 0
    for seq, detections in again.items():
        mine = first.get(to_original.get(seq))
        if mine is None:
            continue  # the detector skipped that frame the first time (it keeps the latest)
        matched += 1
        pick = lambda d: [(t["id"], t["corners_px"], t["center_px"]) for t in d["detections"]]
        if pick(mine) != pick(detections):
            fail(f"replayed image {seq}: detections {pick(detections)}, recorded {pick(mine)}")
        seen_tag += bool(detections["detections"])
        a, b = first_features.get(to_original[seq]), again_features.get(seq)
        if a is None or b is None:
            fail(f"replayed image {seq}: features missing ({a is None}, {b is None})")
        if (a["values"], a["valid"]) != (b["values"], b["valid"]):
            fail(f"replayed image {seq}: features {b['values']}, recorded {a['values']}")
    if matched < 0.8 * len(again) or matched < 0.5 * len(images):
        fail(f"only {matched} of {len(again)} replayed detections have a recorded counterpart ({len(images)} images)")
    if seen_tag == 0:
        fail("the tag is in none of the compared frames: the comparison shows nothing")
    print(json.dumps({"images": len(images), "compared": matched, "with_tag": seen_tag}))


main()
