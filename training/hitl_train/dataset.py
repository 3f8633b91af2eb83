"""The training set: the human-controlled ticks of ``hitl-flow export`` NPZ files (format 1,
docs/recording.md), as observation → human sticks pairs.

A row is a human sample when the arbiter executed the human's command on that tick (``source`` 1)
and the tick had a valid observation. Inside episodes those are the whole demonstration episodes
and the intervention segments of rollouts (the human took over from the policy); repositioning
between episodes is never in an export.
"""

import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import TrainError

FORMAT = 1
SOURCE_HUMAN = 1
KIND_DEMONSTRATION, KIND_ROLLOUT = 0, 1
# human_axes columns the policy outputs: forward, left, yaw (up is held by the vehicle).
TARGET_AXES = (0, 1, 3)
TARGET_NAMES = ("forward", "left", "yaw")

PER_ROW = ("run", "episode_id", "episode_kind", "source", "observation", "observation_valid", "human_axes")
METADATA = ("format", "runs", "flow", "observation_names", "episodes")


@dataclass
class Export:
    """One NPZ as written by ``hitl-flow export``, the arrays training needs."""

    path: Path
    flow: str
    runs: list
    observation_names: list
    episodes: int
    rows: dict
    # What the person gave: the run directories exported into it, or the .npz itself.
    label: str = ""


@dataclass
class TrainingSet:
    """Observations ``x`` (n, features) and human sticks ``y`` (n, 3), with where they came from."""

    x: np.ndarray
    y: np.ndarray
    flows: list
    feature_names: list
    runs: list = field(default_factory=list)
    episodes: int = 0
    demonstration_samples: int = 0
    intervention_samples: int = 0
    skipped_non_finite: int = 0

    def provenance(self) -> dict:
        return {
            "flows": self.flows,
            "runs": list(dict.fromkeys(self.runs)),
            "episodes": self.episodes,
            "human_samples": int(len(self.x)),
            "demonstration_samples": self.demonstration_samples,
            "intervention_samples": self.intervention_samples,
            "features": self.feature_names,
            "targets": list(TARGET_NAMES),
        }


def load_export(path) -> Export:
    """Reads and checks one export; the error names the file and the array that is wrong."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise TrainError(f"{path}: no such file") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise TrainError(
            f"{path}: not a readable NPZ ({e}); make one with `hitl-flow export RUN_DIR --out {path.name}`"
        ) from None
    missing = [name for name in METADATA + PER_ROW if name not in arrays]
    if missing:
        raise TrainError(
            f"{path}: not a hitl-flow export (missing {', '.join(missing)}); make one with "
            f"`hitl-flow export RUN_DIR --out {path.name}`"
        )
    if int(arrays["format"]) != FORMAT:
        raise TrainError(f"{path}: export format {int(arrays['format'])}, this hitl-train reads format {FORMAT}")
    n = len(arrays["source"])
    for name in PER_ROW:
        if len(arrays[name]) != n:
            raise TrainError(f"{path}: '{name}' has {len(arrays[name])} rows, 'source' has {n}")
    observation = arrays["observation"]
    if observation.ndim != 2 or arrays["human_axes"].ndim != 2 or arrays["human_axes"].shape[1] < 4:
        raise TrainError(
            f"{path}: 'observation' must be (N, F) and 'human_axes' (N, 4), not "
            f"{observation.shape} and {arrays['human_axes'].shape}"
        )
    names = [str(s) for s in arrays["observation_names"].reshape(-1)]
    if len(names) != observation.shape[1]:
        raise TrainError(f"{path}: {len(names)} observation_names for {observation.shape[1]} observation columns")
    return Export(
        path=path,
        flow=str(arrays["flow"]),
        runs=[str(s) for s in arrays["runs"].reshape(-1)],
        observation_names=names,
        episodes=len(arrays["episodes"]),
        rows={name: arrays[name] for name in PER_ROW},
        label=str(path),
    )


def human_mask(rows: dict) -> np.ndarray:
    """The rows that are human samples: the human's command executed, the observation valid."""
    return (rows["source"] == SOURCE_HUMAN) & rows["observation_valid"].astype(bool)


def quantise(sticks: np.ndarray, gain: float) -> np.ndarray:
    """The thesis's post-processing of human sticks, sgn(a) · GV (§5.2.6): the model learns the
    direction, not the pilot's tremor. The sticks already carry the teleop's dead zone."""
    return (np.sign(sticks) * gain).astype(np.float32)


def training_set(exports, features: int, gain=None) -> TrainingSet:
    """The human samples of every export: the first ``features`` observation columns and the
    sticks (quantised with ``gain`` unless it is None). Exports of several flows combine (the
    demonstrations of a collection flow with the interventions of a rollout flow, as in the
    thesis) when they observe the same values; else the error names both."""
    if not exports:
        raise TrainError("no data given: pass run directories or .npz exports")
    first = exports[0]
    for other in exports[1:]:
        if other.observation_names[:features] != first.observation_names[:features]:
            raise TrainError(
                f"{other.label} (flow '{other.flow}') observes {other.observation_names[:features]} but "
                f"{first.label} (flow '{first.flow}') observes {first.observation_names[:features]}: "
                "a policy learns from one observation layout; train on recordings of the same detector"
            )
    xs, ys = [], []
    flows = list(dict.fromkeys(e.flow for e in exports))
    result = TrainingSet(x=None, y=None, flows=flows, feature_names=first.observation_names[:features])
    for export in exports:
        width = len(export.observation_names)
        if width < features:
            raise TrainError(
                f"{export.label}: observations have {width} values ({', '.join(export.observation_names)}), "
                f"the model takes {features} (--features)"
            )
        rows = export.rows
        mask = human_mask(rows)
        x = rows["observation"][mask][:, :features].astype(np.float32)
        y = rows["human_axes"][mask][:, TARGET_AXES].astype(np.float32)
        finite = np.isfinite(x).all(axis=1) & np.isfinite(y).all(axis=1)
        result.skipped_non_finite += int((~finite).sum())
        x, y = x[finite], y[finite]
        kinds = rows["episode_kind"][mask][finite]
        result.demonstration_samples += int((kinds == KIND_DEMONSTRATION).sum())
        result.intervention_samples += int((kinds == KIND_ROLLOUT).sum())
        episodes = {(int(r), int(e)) for r, e in zip(rows["run"][mask][finite], rows["episode_id"][mask][finite])}
        result.episodes += len(episodes)
        used_runs = sorted({r for r, _ in episodes})
        result.runs += [export.runs[r] for r in used_runs if 0 <= r < len(export.runs)]
        xs.append(x)
        ys.append(quantise(y, gain) if gain is not None else y)
    result.x = np.concatenate(xs)
    result.y = np.concatenate(ys)
    if len(result.x) == 0:
        where = ", ".join(e.label for e in exports)
        raise TrainError(f"no human-controlled ticks in {where}: record demonstrations or interventions first")
    return result
