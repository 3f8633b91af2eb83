"""The loop's decisions from the run manifest: which change calls for a retrain, what is logged,
and that the watcher sees every atomic rewrite. Manifests are written here as the recorder
writes them (docs/recording.md), renamed into place."""

import json
import os

from hitl_train import decide
from hitl_train.loop import ManifestWatch


def episode(eid, kind="rollout", end="unfinished", interventions=0, saved=False, file=None):
    return {
        "id": eid, "kind": kind, "end": end, "outcome": "success" if end == "ended" else "",
        "interventions": interventions, "human_samples": 40 * interventions, "ticks": 200,
        "file": file or f"episode-{eid:06d}.mcap", "saved": saved,
    }


def manifest(*episodes, complete=False, flow="sim-goto-tag"):
    return {"format": 1, "flow": flow, "run": "r", "complete": complete, "episodes": list(episodes), "files": []}


def write(run_dir, content):
    tmp = run_dir / "manifest.json.tmp"
    tmp.write_text(json.dumps(content))
    os.replace(tmp, run_dir / "manifest.json")


def test_only_a_saved_ended_episode_with_an_intervention_triggers():
    cases = [
        (episode(1), False),                                                   # still flying
        (episode(1, end="ended", interventions=2), False),                     # ended, not yet on disk
        (episode(1, end="ended", interventions=0, saved=True), False),         # the policy did it alone
        (episode(1, end="ended", interventions=1, saved=True), True),
        (episode(1, kind="demonstration", end="ended", saved=True), False),    # demonstrations count no interventions
        (episode(1, end="discarded", interventions=1, saved=True), False),
        (episode(1, end="unfinished", interventions=1, saved=True), False),    # the run stopped mid-episode
    ]
    for entry, triggers in cases:
        assert bool(decide.decide(manifest(entry), set()).retrain_for) == triggers, entry


def test_each_episode_triggers_once_and_together_when_several_are_ready():
    handled = set()
    steps = [
        (manifest(episode(1)), []),
        (manifest(episode(1, end="ended", interventions=1)), []),
        (manifest(episode(1, end="ended", interventions=1, saved=True)), [1]),
        (manifest(episode(1, end="ended", interventions=1, saved=True), episode(2)), []),
        # Two episodes ended while a retrain ran: both are ready in one manifest.
        (manifest(episode(1, end="ended", interventions=1, saved=True),
                  episode(2, end="ended", interventions=3, saved=True),
                  episode(3, end="ended", interventions=1, saved=True)), [2, 3]),
        (manifest(episode(1, end="ended", interventions=1, saved=True),
                  episode(2, end="ended", interventions=3, saved=True),
                  episode(3, end="ended", interventions=1, saved=True), complete=True), []),
    ]
    for content, want in steps:
        decision = decide.decide(content, handled)
        assert [eid for _, eid in decision.retrain_for] == want, content
        handled.update(k for k, _ in decision.retrain_for)
    assert decision.complete


def test_a_repeated_episode_id_is_a_new_episode():
    # A restarted arbiter numbers from 1 again; the recorder names the second file -2.
    first = episode(1, end="ended", interventions=1, saved=True)
    again = episode(1, end="ended", interventions=1, saved=True, file="episode-000001-2.mcap")
    handled = {decide.key(first)}
    assert [k for k, _ in decide.decide(manifest(first, again), handled).retrain_for] == ["episode-000001-2.mcap"]


def test_events_one_line_each():
    a = manifest(episode(1))
    b = manifest(episode(1, end="ended", interventions=2))
    c = manifest(episode(1, end="ended", interventions=2, saved=True), episode(2), complete=True)
    assert decide.events(None, a) == ["episode 1 (rollout) started"]
    assert decide.events(a, b) == ["episode 1 ended: success, 2 intervention(s), 80 human samples"]
    assert decide.events(b, c) == ["episode 1 saved", "episode 2 (rollout) started", "the run is complete (the recorder stopped)"]
    assert decide.events(c, c) == []


def test_the_watch_sees_every_rewrite(tmp_path):
    watch = ManifestWatch(tmp_path / "manifest.json")
    assert watch.poll() is None, "no manifest yet"
    write(tmp_path, manifest(episode(1)))
    assert watch.poll()["episodes"][0]["end"] == "unfinished"
    assert watch.poll() is None, "unchanged"
    for n in range(2, 30):
        # Rewrites in quick succession, each of the same size (a reused inode, one mtime tick).
        write(tmp_path, manifest(episode(n)))
        assert watch.poll()["episodes"][0]["id"] == n
