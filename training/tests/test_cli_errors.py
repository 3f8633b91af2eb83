"""Bad input to the command line: one clear message naming the file and the fix, exit code 1,
never a traceback. Run as a person runs it, in a subprocess."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hitl_train.errors import TrainError
from hitl_train.flow_cli import find_binary
from synthetic import mixed_episodes, tick, write_export

TRAINING = Path(__file__).resolve().parents[1]


def hitl_train(*args, env=None):
    done = subprocess.run(
        [sys.executable, "-m", "hitl_train", *map(str, args)],
        cwd=TRAINING, capture_output=True, text=True, timeout=120, env={**os.environ, **(env or {})},
    )
    assert "Traceback" not in done.stderr, done.stderr
    return done


def refused(*args, env=None) -> str:
    done = hitl_train(*args, env=env)
    assert done.returncode == 1, (done.returncode, done.stderr)
    return done.stderr


@pytest.fixture
def hitl_flow_bin():
    try:
        return str(find_binary())
    except TrainError as e:
        pytest.fail(f"these tests run the real hitl-flow: {e}")


def run_dir(parent: Path, name: str, flow: str) -> Path:
    run = parent / name
    run.mkdir(parents=True)
    (run / "manifest.json").write_text(json.dumps({"format": 1, "flow": flow, "run": name, "complete": False, "episodes": [], "files": []}))
    return run


def test_empty_directory(tmp_path):
    (tmp_path / "empty").mkdir()
    said = refused("fit", tmp_path / "empty", "--out", tmp_path / "m.onnx")
    assert "empty: empty directory, not a run; a run directory holds manifest.json and episode-*.mcap" in said


def test_not_a_run_directory(tmp_path):
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("x")
    said = refused("fit", tmp_path / "notes", "--out", tmp_path / "m.onnx")
    assert "notes: not a run directory (no manifest.json) nor a directory of runs" in said


def test_missing_path(tmp_path):
    said = refused("fit", tmp_path / "nowhere", "--out", tmp_path / "m.onnx")
    assert "nowhere: no such file or directory" in said
    said = refused("fit", tmp_path / "nowhere.npz", "--out", tmp_path / "m.onnx")
    assert "nowhere.npz: no such file" in said


def test_runs_of_another_flow_than_fit_flow(tmp_path):
    a = run_dir(tmp_path, "2026-01-01T00-00-00Z-sim-collect", "sim-collect")
    b = run_dir(tmp_path, "2026-01-01T00-10-00Z-other", "other")
    said = refused("fit", a, b, "--out", tmp_path / "m.onnx", "--flow", "sim-collect")
    assert f"{b} is a recording of flow 'other', not --flow 'sim-collect': leave it out, or drop --flow" in said
    export = tmp_path / "other.npz"
    write_export(export, mixed_episodes(), flow="other")
    said = refused("fit", export, "--out", tmp_path / "m.onnx", "--flow", "sim-collect")
    assert f"{export} is an export of flow 'other', not --flow 'sim-collect'" in said


def test_no_human_ticks(tmp_path):
    path = tmp_path / "rollouts.npz"
    write_export(path, [(0, 1, "rollout", [tick(source="policy")] * 20)])
    said = refused("fit", path, "--out", tmp_path / "m.onnx")
    assert f"no human-controlled ticks in {path}: record demonstrations or interventions first" in said
    assert not (tmp_path / "m.onnx").exists()


def test_not_an_export(tmp_path):
    path = tmp_path / "demos.npz"
    path.write_bytes(b"\x00" * 100)
    assert "demos.npz: not a readable NPZ" in refused("fit", path, "--out", tmp_path / "m.onnx")


def test_bad_options(tmp_path):
    path = tmp_path / "e.npz"
    write_export(path, mixed_episodes())
    assert "name it something.onnx" in refused("fit", path, "--out", tmp_path / "m.txt")
    assert "--epochs must be at least 1, not 0" in refused("fit", path, "--out", tmp_path / "m.onnx", "--epochs", "0")
    assert "HITL_FLOW_BIN=/nonexistent/hitl-flow is not an executable file" in refused(
        "loop", tmp_path, "--flow", "f", env={"HITL_FLOW_BIN": "/nonexistent/hitl-flow"}
    )


def test_fit_on_an_export_writes_the_model(tmp_path):
    path = tmp_path / "e.npz"
    write_export(path, mixed_episodes())
    done = hitl_train("fit", path, "--out", tmp_path / "m.onnx", "--epochs", "5")
    assert done.returncode == 0, done.stderr
    assert "42 human samples from 2 episode(s) of 1 run(s) of flow 'sim-collect' (30 in demonstrations, 12 in interventions)" in done.stderr
    assert "epoch 5/5  mse" in done.stderr and (tmp_path / "m.onnx").is_file()


def test_loop_refuses_a_run_of_another_flow(tmp_path, hitl_flow_bin):
    run = run_dir(tmp_path, "2026-01-01T00-00-00Z-sim-collect", "sim-collect")
    said = refused("loop", run, "--flow", "sim-goto-tag", env={"HITL_FLOW_BIN": hitl_flow_bin})
    assert f"{run} is a recording of flow 'sim-collect', not --flow 'sim-goto-tag'" in said


def test_loop_on_a_directory_of_runs_says_to_name_one_or_wait(tmp_path, hitl_flow_bin):
    run_dir(tmp_path / "recordings", "run", "sim-goto-tag")
    said = refused("loop", tmp_path / "recordings", "--flow", "sim-goto-tag", env={"HITL_FLOW_BIN": hitl_flow_bin})
    assert "is a directory of runs, not one run: name the run directory, or pass --wait" in said
