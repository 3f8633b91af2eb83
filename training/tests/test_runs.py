"""Run directories: the snapshot of a run being recorded that the loop exports (only saved
episodes, each once), and grouping runs by flow."""

import json

import pytest

from hitl_train import runs
from hitl_train.errors import TrainError
from test_decide import episode, manifest


def recorded(tmp_path, content):
    run = tmp_path / "2026-12-15T00-00-00Z-sim-goto-tag"
    run.mkdir()
    content["files"] = [
        {"name": e["file"], "role": "episode", "episode_id": e["id"], "closed": e["saved"]} for e in content["episodes"]
    ] + [{"name": "between-0000.mcap", "role": "between", "episode_id": None, "closed": True}]
    for f in content["files"]:
        (run / f["name"]).write_bytes(b"mcap " + f["name"].encode())
    (run / "manifest.json").write_text(json.dumps(content))
    return run


def test_the_snapshot_holds_the_saved_episodes_not_yet_exported(tmp_path):
    run = recorded(tmp_path, manifest(
        episode(1, end="ended", interventions=1, saved=True),
        episode(2, end="ended", saved=True),
        episode(3, end="ended", interventions=2),  # ended, not yet on disk
        episode(4),                                 # still flying: its file is being written
    ))
    content = runs.read_manifest(run)
    first = runs.saved_snapshot(run, content, tmp_path / "s1")
    assert first.name == run.name, "the export names the run by its manifest, the snapshot keeps the name too"
    assert sorted(p.name for p in first.iterdir()) == ["episode-000001.mcap", "episode-000002.mcap", "manifest.json"]
    assert (first / "episode-000001.mcap").read_bytes() == b"mcap episode-000001.mcap"
    limited = json.loads((first / "manifest.json").read_text())
    assert [e["id"] for e in limited["episodes"]] == [1, 2]
    assert [f["name"] for f in limited["files"]] == ["episode-000001.mcap", "episode-000002.mcap"]
    assert limited["flow"] == "sim-goto-tag" and limited["run"] == content["run"]

    later = manifest(
        episode(1, end="ended", interventions=1, saved=True),
        episode(2, end="ended", saved=True),
        episode(3, end="ended", interventions=2, saved=True),
        episode(4),
    )
    second = runs.saved_snapshot(run, later, tmp_path / "s2", skip={"episode-000001.mcap", "episode-000002.mcap"})
    assert sorted(p.name for p in second.iterdir()) == ["episode-000003.mcap", "manifest.json"]
    assert runs.saved_snapshot(run, later, tmp_path / "s3", skip={f"episode-00000{i}.mcap" for i in (1, 2, 3)}) is None


def test_runs_group_by_flow_and_a_flow_filter_refuses_others(tmp_path):
    made = []
    for name, flow in [("a", "sim-collect"), ("b", "sim-goto-tag"), ("c", "sim-collect")]:
        run = tmp_path / name
        run.mkdir()
        (run / "manifest.json").write_text(json.dumps(manifest(flow=flow)))
        made.append(run)
    assert runs.by_flow(made) == {"sim-collect": [made[0], made[2]], "sim-goto-tag": [made[1]]}
    with pytest.raises(TrainError, match=r"b is a recording of flow 'sim-goto-tag', not --flow 'sim-collect'"):
        runs.by_flow(made, only="sim-collect")


def test_a_directory_of_runs_expands_to_its_runs(tmp_path):
    for name in ("2026-01-02T00-00-00Z-x", "2026-01-01T00-00-00Z-x"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "manifest.json").write_text(json.dumps(manifest()))
    (tmp_path / "notes").mkdir()
    assert [p.name for p in runs.expand(tmp_path)] == ["2026-01-01T00-00-00Z-x", "2026-01-02T00-00-00Z-x"]


def test_a_manifest_that_is_not_one(tmp_path):
    (tmp_path / "manifest.json").write_text("{ half")
    with pytest.raises(TrainError, match=r"manifest.json: not JSON .*written by the recorder"):
        runs.read_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"flow": "x"}))
    with pytest.raises(TrainError, match=r"not a recorder manifest \(no 'episodes' list\)"):
        runs.read_manifest(tmp_path)
