"""Which rows of an export are trained on: exactly the human-controlled ticks with a valid
observation — whole demonstrations and the intervention segments of rollouts."""

import numpy as np
import pytest

from hitl_train import dataset
from hitl_train.errors import TrainError
from synthetic import mixed_episodes, tick, write_export


def rows_of(training: dataset.TrainingSet):
    # With all 9 values the last (area_fraction) is the synthetic export's row number.
    return training.x[:, 8].astype(int).tolist()


def test_selects_exactly_the_human_rows_with_valid_observations(tmp_path):
    path = tmp_path / "export.npz"
    human = write_export(path, mixed_episodes())
    export = dataset.load_export(path)
    assert np.flatnonzero(dataset.human_mask(export.rows)).tolist() == human
    assert rows_of(dataset.training_set([export], features=9)) == human
    training = dataset.training_set([export], features=8)
    # 20 + 10 demonstration ticks, 12 valid intervention ticks: never policy, none, failsafe or
    # invalid ones.
    assert len(human) == 42
    assert training.demonstration_samples == 30 and training.intervention_samples == 12
    assert training.episodes == 2, "the policy-only rollout contributes nothing"
    assert training.x.shape == (42, 8) and training.y.shape == (42, 3)
    assert training.feature_names == [f"corner{i}_{a}" for i in range(4) for a in "xy"]


def test_targets_are_forward_left_yaw_quantised(tmp_path):
    path = tmp_path / "export.npz"
    write_export(path, [(0, 1, "demonstration", [tick(sticks=(0.9, -0.2, 0.7, 0.3))] * 3)])
    export = dataset.load_export(path)
    quantised = dataset.training_set([export], features=8, gain=0.5)
    assert quantised.y.tolist() == [[0.5, -0.5, 0.5]] * 3, "sgn(a)·0.5 of forward, left, yaw (up dropped)"
    raw = dataset.training_set([export], features=8, gain=None)
    assert np.allclose(raw.y, [[0.9, -0.2, 0.3]] * 3)


def test_exports_of_several_runs_and_files_combine(tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    write_export(a, mixed_episodes(), runs=("run-a",))
    write_export(b, [(0, 7, "demonstration", [tick()] * 5)], runs=("run-b",))
    training = dataset.training_set([dataset.load_export(a), dataset.load_export(b)], features=8)
    assert len(training.x) == 47 and training.episodes == 3
    assert sorted(set(training.runs)) == ["run-a", "run-b"]


def test_no_human_ticks_is_a_clear_error(tmp_path):
    path = tmp_path / "policy-only.npz"
    write_export(path, [(0, 1, "rollout", [tick(source="policy")] * 10 + [tick(valid=False)] * 3)])
    with pytest.raises(TrainError, match=r"no human-controlled ticks in .*policy-only.npz: record demonstrations or interventions first"):
        dataset.training_set([dataset.load_export(path)], features=8)


def test_flows_that_observe_the_same_combine_others_are_refused(tmp_path):
    # Demonstrations of a collection flow and interventions of a rollout flow: one training set.
    a, b, c = tmp_path / "a.npz", tmp_path / "b.npz", tmp_path / "c.npz"
    write_export(a, mixed_episodes(), flow="sim-collect")
    write_export(b, mixed_episodes(), flow="sim-goto-tag")
    both = dataset.training_set([dataset.load_export(a), dataset.load_export(b)], features=8)
    assert len(both.x) == 84 and both.flows == ["sim-collect", "sim-goto-tag"]
    # A flow whose detector gives other values cannot train the same policy.
    write_export(c, mixed_episodes(), flow="other-detector")
    with np.load(c) as data:
        arrays = dict(data)
    arrays["observation_names"] = np.asarray([f"v{i}" for i in range(9)])
    np.savez(c, **arrays)
    with pytest.raises(TrainError, match=r"c.npz \(flow 'other-detector'\) observes \['v0', .* but .*a.npz \(flow 'sim-collect'\) observes \['corner0_x'"):
        dataset.training_set([dataset.load_export(a), dataset.load_export(c)], features=8)


def test_too_few_observation_values_is_refused(tmp_path):
    path = tmp_path / "export.npz"
    write_export(path, mixed_episodes())
    with pytest.raises(TrainError, match=r"observations have 9 values .* the model takes 12 \(--features\)"):
        dataset.training_set([dataset.load_export(path)], features=12)


def test_not_an_export_is_refused(tmp_path):
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip at all")
    with pytest.raises(TrainError, match=r"garbage.npz: not a readable NPZ .*hitl-flow export"):
        dataset.load_export(garbage)
    other = tmp_path / "other.npz"
    np.savez(other, features=np.zeros((3, 8)))
    with pytest.raises(TrainError, match=r"other.npz: not a hitl-flow export \(missing format, runs"):
        dataset.load_export(other)


def test_ragged_export_is_refused(tmp_path):
    path = tmp_path / "export.npz"
    write_export(path, mixed_episodes())
    with np.load(path) as data:
        arrays = dict(data)
    arrays["human_axes"] = arrays["human_axes"][:-1]
    np.savez(path, **arrays)
    with pytest.raises(TrainError, match=r"'human_axes' has 106 rows, 'source' has 107"):
        dataset.load_export(path)
