"""Run directories as the recorder writes them (docs/recording.md): ``manifest.json`` plus one
MCAP file per episode and per stretch between episodes.

What can be told from the manifest alone is checked here, before any slow work, so a wrong path
or a run of another flow is refused in a line; what needs the MCAP files is ``hitl-flow export``'s.
"""

import json
import os
from pathlib import Path

from .errors import TrainError

MANIFEST = "manifest.json"
LAYOUT = "a run directory holds manifest.json and episode-*.mcap files (docs/recording.md)"


def read_manifest(run_dir) -> dict:
    path = Path(run_dir) / MANIFEST
    try:
        content = path.read_bytes()
    except FileNotFoundError:
        raise TrainError(f"{run_dir}: no {MANIFEST}: not a run directory; {LAYOUT}") from None
    except OSError as e:
        raise TrainError(f"cannot read {path}: {e.strerror or e}") from None
    return parse_manifest(path, content)


def parse_manifest(path, content: bytes) -> dict:
    try:
        manifest = json.loads(content)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise TrainError(f"{path}: not JSON ({e}); a run directory's manifest is written by the recorder") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("episodes"), list):
        raise TrainError(f"{path}: not a recorder manifest (no 'episodes' list)")
    if not isinstance(manifest.get("flow"), str):
        raise TrainError(f"{path}: not a recorder manifest (no 'flow')")
    return manifest


def expand(path) -> list:
    """One run directory, or a directory of runs (each subdirectory with a manifest), as the run
    directories it names, oldest first (run names start with their UTC start)."""
    path = Path(path)
    if not path.exists():
        raise TrainError(f"{path}: no such file or directory")
    if not path.is_dir():
        raise TrainError(f"{path}: neither a run directory nor an .npz export")
    if (path / MANIFEST).exists():
        return [path]
    runs = sorted(p for p in path.iterdir() if (p / MANIFEST).is_file())
    if runs:
        return runs
    if not any(path.iterdir()):
        raise TrainError(f"{path}: empty directory, not a run; {LAYOUT}")
    raise TrainError(f"{path}: not a run directory (no {MANIFEST}) nor a directory of runs; {LAYOUT}")


def by_flow(run_dirs, only=None) -> dict:
    """Run directories grouped by the flow they recorded (``hitl-flow export`` takes one flow at
    a time), in the order given; with ``only``, a run of another flow is an error."""
    groups = {}
    for run in run_dirs:
        recorded = read_manifest(run)["flow"]
        if only is not None and recorded != only:
            raise TrainError(
                f"{run} is a recording of flow '{recorded}', not --flow '{only}': leave it out, or drop --flow"
            )
        groups.setdefault(recorded, []).append(run)
    return groups


def saved_episodes(manifest: dict) -> list:
    return [e for e in manifest["episodes"] if e.get("saved") and e.get("end") == "ended"]


def saved_snapshot(run_dir, manifest: dict, into, skip=()):
    """A run directory under ``into`` (same name) holding only the episodes the recorder has
    acknowledged as saved, but those whose file is in ``skip``: a manifest limited to them and
    links to their closed files; None when there are none. The run is still being recorded;
    exporting the snapshot never reads a file still being written."""
    run_dir = Path(run_dir).absolute()
    episodes = [e for e in saved_episodes(manifest) if e["file"] not in skip]
    if not episodes:
        return None
    snapshot = Path(into) / run_dir.name
    snapshot.mkdir(parents=True, exist_ok=True)
    files = {e["file"] for e in episodes}
    for name in files:
        link = snapshot / name
        if not link.exists():
            os.symlink(run_dir / name, link)
    limited = dict(manifest)
    limited["episodes"] = episodes
    limited["files"] = [f for f in manifest.get("files", []) if f.get("name") in files]
    (snapshot / MANIFEST).write_text(json.dumps(limited))
    return snapshot
