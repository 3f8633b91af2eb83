"""``hitl-train loop`` as a process, with the real hitl-flow, on a run whose manifest the test
rewrites as the recorder does: each change is logged, a saved episode with an intervention
starts a retrain, the export's own error reaches the log (the episode file is no MCAP), the loop
ends when the run is complete, and SIGTERM stops it. Synchronised on the loop's log lines."""

import json
import os
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from hitl_train.errors import TrainError
from hitl_train.flow_cli import find_binary
from test_decide import episode

TRAINING = Path(__file__).resolve().parents[1]


class LoopProcess:
    def __init__(self, *args):
        try:
            binary = str(find_binary())
        except TrainError as e:
            pytest.fail(f"this test runs the real hitl-flow: {e}")
        self.process = subprocess.Popen(
            [sys.executable, "-m", "hitl_train", "loop", *map(str, args)],
            cwd=TRAINING, stderr=subprocess.PIPE, text=True, env={**os.environ, "HITL_FLOW_BIN": binary},
        )
        self.lines, self.seen = queue.Queue(), []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.process.stderr:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)

    def wait_for(self, needle, timeout=60):
        while True:
            try:
                line = self.lines.get(timeout=timeout)
            except queue.Empty:
                pytest.fail(f"no line with {needle!r} within {timeout} s:\n" + "\n".join(self.seen))
            if line is None:
                pytest.fail(f"the loop ended before {needle!r}:\n" + "\n".join(self.seen))
            self.seen.append(line)
            assert "Traceback" not in line, "\n".join(self.seen)
            if needle in line:
                return line

    def exit_code(self, timeout=60):
        return self.process.wait(timeout=timeout)


def write_manifest(run: Path, episodes, complete=False):
    content = {
        "format": 1, "flow": "sim-goto-tag", "run": run.name, "recorder": "recorder",
        "started_ns": 1, "updated_ns": 2, "complete": complete, "episodes": episodes, "inputs": {},
        "models": {}, "undecodable": 0,
        "files": [
            {"name": e["file"], "role": "episode", "episode_id": e["id"], "queued": {}, "written": {}, "closed": e["saved"], "error": None}
            for e in episodes
        ],
    }
    for e in episodes:
        e.update({"started_ns": 1, "ended_ns": 2, "duration_s": 1.0, "models": []})
    tmp = run / "manifest.json.tmp"
    tmp.write_text(json.dumps(content))
    os.replace(tmp, run / "manifest.json")


def test_the_loop_follows_the_manifest_and_retrains_after_an_intervention(tmp_path):
    run = tmp_path / "2026-12-15T00-00-00Z-sim-goto-tag"
    run.mkdir()
    (run / "episode-000001.mcap").write_bytes(b"not an mcap file")
    write_manifest(run, [episode(1)])
    loop = LoopProcess(run, "--flow", "sim-goto-tag", "--epochs", "5")
    loop.wait_for("watching")
    loop.wait_for("episode 1 (rollout) started")
    write_manifest(run, [episode(1, end="ended", interventions=2)])
    loop.wait_for("episode 1 ended: success, 2 intervention(s), 80 human samples")
    write_manifest(run, [episode(1, end="ended", interventions=2, saved=True), episode(2)])
    loop.wait_for("episode 1 saved")
    loop.wait_for("episode 2 (rollout) started")
    loop.wait_for("retrain 1: after episode 1, from scratch on all human data so far")
    failed = loop.wait_for("retrain failed, the flow keeps its model: hitl-flow export could not read")
    loop.wait_for("episode-000001.mcap: not an MCAP file")
    # An episode without an intervention is no reason to retrain; the run's end stops the loop.
    write_manifest(run, [episode(1, end="ended", interventions=2, saved=True), episode(2, end="ended", saved=True)], complete=True)
    loop.wait_for("episode 2 ended: success, 0 intervention(s)")
    loop.wait_for("the run is complete")
    loop.wait_for("done: 0 retrain(s)")
    assert loop.exit_code() == 0
    assert sum("retrain 1:" in line for line in loop.seen) == 1, failed


def test_sigterm_stops_the_loop(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    write_manifest(run, [episode(1)])
    loop = LoopProcess(run, "--flow", "sim-goto-tag")
    loop.wait_for("episode 1 (rollout) started")
    loop.process.send_signal(signal.SIGTERM)
    loop.wait_for("interrupted after 0 retrain(s)")
    assert loop.exit_code() == 130


def test_wait_takes_the_next_run_of_the_flow(tmp_path):
    recordings = tmp_path / "recordings"
    (recordings / "old").mkdir(parents=True)
    write_manifest(recordings / "old", [episode(1)])
    loop = LoopProcess(recordings, "--wait", "--flow", "sim-goto-tag")
    loop.wait_for("waiting for the next run of flow 'sim-goto-tag' to start in")
    other = recordings / "2026-12-15T00-00-00Z-other"
    other.mkdir()
    (other / "manifest.json").write_text(json.dumps({"flow": "other", "episodes": []}))
    loop.wait_for("run 2026-12-15T00-00-00Z-other is of another flow; still waiting")
    new = recordings / "2026-12-15T00-00-01Z-sim-goto-tag"
    new.mkdir()
    write_manifest(new, [episode(1)])
    loop.wait_for("run 2026-12-15T00-00-01Z-sim-goto-tag started")
    loop.wait_for(f"watching {new}")
    write_manifest(new, [episode(1, end="ended", saved=True)], complete=True)
    loop.wait_for("done: 0 retrain(s)")
    assert loop.exit_code() == 0
