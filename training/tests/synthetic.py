"""Synthetic ``hitl-flow export`` files (format 1, docs/recording.md) built from a list of
episodes, each a list of ticks, so a test knows exactly which rows are human samples.

Every tick's observation carries its row number in the last column (``area_fraction``, which the
model does not read) and a deterministic function of it in the corners, so a selected sample
tells which row it came from.
"""

import numpy as np

SOURCE = {"none": 0, "human": 1, "policy": 2, "failsafe": 3, "estop": 4, "script": 5}
KIND = {"demonstration": 0, "rollout": 1}
FEATURES = [f"corner{i}_{axis}" for i in range(4) for axis in "xy"] + ["area_fraction"]
STATES = ["Idle", "Demonstrating", "Autonomous", "Intervening", "Sleep"]


def tick(source="human", valid=True, intervention=False, sticks=(0.5, 0.0, 0.0, -0.5)):
    return {"source": source, "valid": valid, "intervention": intervention, "sticks": sticks}


def corners(row: int) -> list:
    return [((row * 7 + k * 3) % 100) / 100.0 for k in range(8)]


def write_export(path, episodes, flow="sim-collect", runs=("2026-12-15T00-00-00Z-sim-collect",)):
    """``episodes``: list of (run index, episode id, kind, [tick, ...]). Returns the row numbers
    that are human samples (human source, valid observation)."""
    columns = {name: [] for name in (
        "tick_ns", "run", "episode_id", "episode_kind", "source", "intervention", "deadman", "state",
        "observation", "observation_valid", "human_axes", "human_command", "executed_command", "policy_action",
    )}
    human_rows = []
    row = 0
    for run, episode_id, kind, ticks in episodes:
        for t in ticks:
            source = SOURCE[t["source"]]
            columns["tick_ns"].append(1_000_000_000 + row * 20_000_000)
            columns["run"].append(run)
            columns["episode_id"].append(episode_id)
            columns["episode_kind"].append(KIND[kind])
            columns["source"].append(source)
            columns["intervention"].append(t["intervention"])
            columns["deadman"].append(source == SOURCE["policy"])
            columns["state"].append(1 if kind == "demonstration" else 2)
            observation = corners(row) + [float(row)] if t["valid"] else [0.0] * 9
            columns["observation"].append(observation)
            columns["observation_valid"].append(t["valid"])
            columns["human_axes"].append(list(t["sticks"]))
            columns["human_command"].append([s * 2.0 for s in t["sticks"]])
            columns["executed_command"].append([s * 2.0 for s in t["sticks"]])
            columns["policy_action"].append([0.1, 0.2, 0.3] if source == SOURCE["policy"] else [np.nan] * 3)
            if source == SOURCE["human"] and t["valid"]:
                human_rows.append(row)
            row += 1
    dtypes = {
        "tick_ns": np.int64, "run": np.int32, "episode_id": np.int64, "episode_kind": np.int8,
        "source": np.int8, "intervention": np.bool_, "deadman": np.bool_, "state": np.int8,
        "observation": np.float32, "observation_valid": np.bool_, "human_axes": np.float32,
        "human_command": np.float32, "executed_command": np.float32, "policy_action": np.float32,
    }
    arrays = {name: np.asarray(values, dtype=dtypes[name]) for name, values in columns.items()}
    arrays["observation"] = arrays["observation"].reshape(-1, 9)
    for name in ("human_axes", "human_command", "executed_command"):
        arrays[name] = arrays[name].reshape(-1, 4)
    arrays["policy_action"] = arrays["policy_action"].reshape(-1, 3)
    listed = [(run, eid) for run, eid, _, _ in episodes]
    np.savez(
        path,
        format=np.int32(1),
        runs=np.asarray(runs, dtype=str),
        flow=np.asarray(flow, dtype=str),
        state_names=np.asarray(STATES, dtype=str),
        source_names=np.asarray(list(SOURCE), dtype=str),
        observation_names=np.asarray(FEATURES, dtype=str),
        axis_names=np.asarray(["forward", "left", "up", "yaw"], dtype=str),
        episodes=np.asarray(listed, dtype=np.int64).reshape(-1, 2),
        episode_outcome=np.asarray(["success"] * len(listed), dtype=str),
        episode_interventions=np.asarray(
            [int(any(t["intervention"] for t in ticks)) for _, _, _, ticks in episodes], dtype=np.int32
        ),
        **arrays,
    )
    return human_rows


def mixed_episodes():
    """A demonstration (with ticks before the tag is seen, and hovering with no stick), a
    rollout with an intervention segment, a rollout flown by the policy alone, a failsafe tick."""
    demonstration = [tick(valid=False)] * 3 + [tick()] * 20 + [tick(source="none")] * 2 + [tick(sticks=(0.0, 0.5, 0.0, 0.5))] * 10
    intervened = (
        [tick(source="policy")] * 15
        + [tick(intervention=True, sticks=(0.0, -0.5, 0.0, 0.5))] * 12
        + [tick(intervention=True, valid=False)] * 2
        + [tick(source="policy")] * 10
        + [tick(source="failsafe")] * 3
    )
    autonomous = [tick(source="policy")] * 30
    return [(0, 1, "demonstration", demonstration), (0, 2, "rollout", intervened), (0, 3, "rollout", autonomous)]
