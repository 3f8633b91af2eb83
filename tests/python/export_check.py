"""Checks `hitl-flow export` and `hitl-flow recover` independently of hitl-flow (tests/export.rs),
with NumPy and the Python `mcap` package.

    export_check.py export NPZ RUN_DIR...      # the NPZ against the runs' episode files
    export_check.py damaged FILE RECOVERED     # a recovered file against the damaged original

`export`: every row is a ControlTick of an episode file (the row count is theirs), in order, and
each array holds what the MCAP messages say — the tick's own fields, and the latest Features,
HumanInput and PolicyAction by log time at or before the tick (human rows' `human_axes` are the
HumanInput values). `damaged`: the messages a stream reader gets from the damaged file's complete
chunks are exactly those of the recovered file, which has a summary an indexed reader opens.
Prints one JSON summary line; exits non-zero with the reason when anything does not hold.
"""

import bisect
import json
import os
import sys

import numpy as np
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

SOURCES = ["none", "human", "policy", "failsafe", "estop", "script"]
KINDS = {"demonstration": 0, "rollout": 1, None: -1}


def fail(message):
    print(f"export_check: {message}", file=sys.stderr)
    sys.exit(1)


def check(condition, message):
    if not condition:
        fail(message)


def stream(path):
    """The file's messages from its complete records as a stream reader gets them, up to the
    damage: ([(channel, message)], complete chunks, bytes after the last complete record)."""
    channels, messages, chunks, readable = {}, [], 0, 0
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        try:
            # emit_chunks: a chunk counts only once it was read whole, then its records follow.
            for record in StreamReader(f, emit_chunks=True).records:
                readable = f.tell()
                if isinstance(record, Chunk):
                    chunks += 1
                    for inner in breakup_chunk(record, validate_crc=True):
                        take(inner, channels, messages)
                else:
                    take(record, channels, messages)
        except Exception:  # the damage: where a file whose writer died stops
            pass
    return messages, chunks, size - readable


def take(record, channels, messages):
    if isinstance(record, Channel):
        channels[record.id] = record
    elif isinstance(record, Message):
        messages.append((channels[record.channel_id], record))


def expected_rows(path):
    """The rows one episode file should give, computed from its messages."""
    series = {"ControlTick": [], "Features": [], "HumanInput": [], "PolicyAction": []}
    for channel, message in stream(path)[0]:
        kind = channel.metadata.get("hitl.type")
        if kind in series:
            series[kind].append((message.log_time, json.loads(message.data)))
    for kind in ("Features", "HumanInput", "PolicyAction"):
        series[kind].sort(key=lambda item: item[0])

    def latest(kind, time):
        times = [t for t, _ in series[kind]]
        i = bisect.bisect_right(times, time)
        return series[kind][i - 1][1] if i > 0 else None

    rows = []
    for time, tick in series["ControlTick"]:
        features, human, action = (latest(k, time) for k in ("Features", "HumanInput", "PolicyAction"))
        axes = (human["axes"] + [0.0] * 4)[:4] if human else [0.0] * 4
        rows.append({
            "tick_ns": tick["header"]["stamp_ns"],
            "episode_id": tick["episode_id"],
            "episode_kind": KINDS[tick.get("episode_kind")],
            "source": SOURCES.index(tick["source"]),
            "intervention": tick["intervention"],
            "deadman": tick["deadman"],
            "state": tick["state"],
            "observation": features["values"] if features else None,
            "observation_valid": bool(features and features["valid"]),
            "human_axes": axes,
            "human_command": velocity(tick["human_command"]),
            "executed_command": velocity(tick["executed_command"]),
            "policy_action": action["action"] if action else None,
        })
    return rows


def velocity(v):
    return [v["vx_m_s"], v["vy_m_s"], v["vz_m_s"], v["yaw_rate_rad_s"]]


def f32(values):
    return np.asarray(values, dtype=np.float32)


def check_export(npz_path, run_dirs):
    data = np.load(npz_path, allow_pickle=False)
    check(int(data["format"]) == 1, f"format {data['format']}")
    check(list(data["source_names"]) == SOURCES, f"source_names {data['source_names']}")
    check(list(data["axis_names"]) == ["forward", "left", "up", "yaw"], "axis_names")
    runs = [json.load(open(os.path.join(d, "manifest.json"))) for d in run_dirs]
    check(list(data["runs"]) == [m["run"] for m in runs], f"runs {data['runs']}")
    check(str(data["flow"]) == runs[0]["flow"], f"flow {data['flow']}")
    n = len(data["tick_ns"])
    width = data["observation"].shape[1]
    check(width == len(data["observation_names"]), "observation width and names")
    state_names = list(data["state_names"])
    row, human_rows, episodes = 0, 0, []
    for run_index, (run_dir, manifest) in enumerate(zip(run_dirs, runs)):
        for entry in manifest["files"]:
            if entry["role"] != "episode":
                continue
            rows = expected_rows(os.path.join(run_dir, entry["name"]))
            if rows:
                episode = next((e for e in manifest["episodes"] if e["file"] == entry["name"]), {})
                episodes.append((run_index, entry["episode_id"], episode.get("outcome", ""),
                                 episode.get("interventions", 0)))
            for want in rows:
                where = f"row {row} ({entry['name']})"
                check(row < n, f"more ControlTicks in the episode files than the {n} rows")
                check(data["run"][row] == run_index, f"{where}: run")
                for name in ("tick_ns", "episode_id", "episode_kind", "source", "intervention",
                             "deadman", "observation_valid"):
                    check(data[name][row] == want[name], f"{where}: {name} {data[name][row]} != {want[name]}")
                check(state_names[data["state"][row]] == want["state"], f"{where}: state")
                for name in ("human_axes", "human_command", "executed_command"):
                    check(np.array_equal(data[name][row], f32(want[name])),
                          f"{where}: {name} {data[name][row]} != {want[name]}")
                obs = want["observation"] if want["observation"] is not None else [0.0] * width
                check(np.array_equal(data["observation"][row], f32(obs)), f"{where}: observation")
                action = data["policy_action"][row]
                if want["policy_action"] is None:
                    check(np.isnan(action).all(), f"{where}: policy_action {action}, expected NaN")
                else:
                    check(np.array_equal(action, f32(want["policy_action"])), f"{where}: policy_action")
                human_rows += want["source"] == 1
                row += 1
    check(row == n, f"{n} rows, but the episode files hold {row} ControlTicks")
    check(data["episodes"].tolist() == [[r, e] for r, e, _, _ in episodes], f"episodes {data['episodes']}")
    check(list(data["episode_outcome"]) == [o for _, _, o, _ in episodes], "episode_outcome")
    check(data["episode_interventions"].tolist() == [i for _, _, _, i in episodes], "episode_interventions")
    print(json.dumps({"rows": n, "human_rows": int(human_rows), "episodes": len(episodes)}))


def check_damaged(damaged, recovered):
    messages, chunks, unreadable = stream(damaged)
    with open(recovered, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        check(summary is not None, f"{recovered}: no summary")
        got = [(c.topic, m.log_time, m.sequence, m.data) for _, c, m in reader.iter_messages(log_time_order=False)]
        check(summary.statistics.message_count == len(got), "statistics disagree with the messages")
        attachments = len(summary.attachment_indexes)
        metadata = len(summary.metadata_indexes)
    want = [(c.topic, m.log_time, m.sequence, m.data) for c, m in messages]
    check(got == want, f"recovered {len(got)} messages, the damaged file's complete chunks hold {len(want)}"
          " (or they differ)")
    print(json.dumps({"messages": len(want), "chunks": chunks, "unreadable": unreadable,
                      "attachments": attachments, "metadata": metadata}))


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "export":
        check_export(sys.argv[2], sys.argv[3:])
    elif len(sys.argv) == 4 and sys.argv[1] == "damaged":
        check_damaged(sys.argv[2], sys.argv[3])
    else:
        fail(__doc__)
