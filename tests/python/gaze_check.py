"""Reads a recorder's run directory back with the independent Python `mcap` package and sets the
gaze filter's labels beside the truth: the raw samples (`Gaze`), the filter's (`FilteredGaze`) and
the truth, either the scripted pilot's `gaze_truth` topic or an LSL outlet's truth CSV.

    gaze_check.py RUN_DIR --raw TOPIC_END [--filtered TOPIC_END] [--truth-topic TOPIC_END | --truth-csv PATH]

Prints one JSON line: counts, whether the filter kept the raw samples' order and stamps, and the
confusion of truth label → filtered label over the samples both have. Exits non-zero only when
the recording cannot be read; the caller judges the numbers.
"""

import argparse
import csv
import json
import os
import sys
from collections import Counter, defaultdict

from mcap.reader import make_reader


def messages(run_dir, topic_end):
    """Every message on topics ending in `topic_end`, in log-time order across the run's files."""
    found = []
    for root, _dirs, files in os.walk(run_dir):
        for name in sorted(files):
            if not name.endswith(".mcap"):
                continue
            with open(os.path.join(root, name), "rb") as f:
                for _schema, channel, message in make_reader(f).iter_messages():
                    if channel.topic.endswith(topic_end):
                        found.append((message.log_time, json.loads(message.data)))
    found.sort(key=lambda m: m[0])
    return [m for _, m in found]


def main():
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("run_dir")
    args.add_argument("--raw", required=True)
    args.add_argument("--filtered")
    truth = args.add_mutually_exclusive_group()
    truth.add_argument("--truth-topic")
    truth.add_argument("--truth-csv")
    a = args.parse_args()

    raw = messages(a.run_dir, a.raw)
    filtered = messages(a.run_dir, a.filtered) if a.filtered else []
    by_stamp = {m["header"]["stamp_ns"]: m for m in filtered}
    raw_stamps = [m["header"]["stamp_ns"] for m in raw]
    filtered_stamps = [m["header"]["stamp_ns"] for m in filtered]
    raw_set, filtered_set = set(raw_stamps), set(filtered_stamps)
    summary = {
        "raw": len(raw),
        "filtered": len(filtered),
        # One label per sample, in order: over the samples both topics recorded (the recorder may
        # subscribe to one a moment before the other), the same stamps in the same order.
        "same_order": [s for s in filtered_stamps if s in raw_set] == [s for s in raw_stamps if s in filtered_set],
        "common": len(raw_set & filtered_set),
        "raw_valid": sum(1 for m in raw if m["valid"]),
    }
    if a.truth_topic:
        pairs = [(t["label"], by_stamp.get(t["header"]["stamp_ns"])) for t in messages(a.run_dir, a.truth_topic)]
        summary["truth"] = len(pairs)
    elif a.truth_csv:
        with open(a.truth_csv, newline="") as f:
            rows = list(csv.DictReader(f))
        summary["truth"] = len(rows)
        # The raw samples are the pushed ones in order (none lost is checked by the caller).
        pairs = [(row["label"], by_stamp.get(m["header"]["stamp_ns"])) for row, m in zip(rows, raw)]
        summary["validity_matches"] = sum(
            1 for row, m in zip(rows, raw) if (row["valid"] == "1") == m["valid"]
        )
        # Positions as the truth has them (normalised, origin top left) where the sample is
        # valid; for a full-screen window that is the image's coordinates too.
        summary["y_flipped_right"] = sum(
            1
            for row, m in zip(rows, raw)
            if not m["valid"] or abs(float(row["y"]) - m["y"]) < 1e-4 and abs(float(row["x"]) - m["x"]) < 1e-4
        )
    else:
        pairs = []
    confusion = defaultdict(Counter)
    for label, got in pairs:
        if got is not None:
            confusion[label][got["label"]] += 1
    summary["confusion"] = {label: dict(counts) for label, counts in confusion.items()}
    summary["fixations"] = len({m["fixation"] for m in filtered if m["label"] == "fixation"})
    print(json.dumps(summary))


if __name__ == "__main__":
    sys.exit(main())
