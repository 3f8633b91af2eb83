"""The trained model: the thesis's MLP, deterministic for a seed, and an ONNX file that ONNX
Runtime (the policy operator's runtime) evaluates exactly as torch does, with its contract."""

import json

import numpy as np
import onnxruntime
import torch

from hitl_train import dataset, fitting, model, onnx_export
from synthetic import mixed_episodes, write_export

SETTINGS = model.FitSettings(epochs=40, lr=3e-3, batch=16, seed=3)


def exports(tmp_path):
    path = tmp_path / "export.npz"
    write_export(path, mixed_episodes())
    return [dataset.load_export(path)]


def test_the_thesis_mlp():
    net = model.mlp()
    layers = [type(m).__name__ for m in net]
    assert layers == ["Linear", "ELU", "Linear", "ELU", "Linear"]
    assert [(m.in_features, m.out_features) for m in net if isinstance(m, torch.nn.Linear)] == [(8, 16), (16, 8), (8, 3)]
    assert model.parameter_count(net) == 8 * 16 + 16 + 16 * 8 + 8 + 8 * 3 + 3


def test_onnx_runtime_gives_what_torch_gives(tmp_path):
    data = dataset.training_set(exports(tmp_path), features=8, gain=0.5)
    net, _ = model.fit(data.x, data.y, SETTINGS)
    out = tmp_path / "m.onnx"
    onnx_export.export(net, out, {"test": True}, "m")
    session = onnxruntime.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [(i.name, i.shape) for i in session.get_inputs()] == [("features", [1, 8])]
    assert [(o.name, o.shape) for o in session.get_outputs()] == [("action", [1, 3])]
    inputs = np.random.default_rng(0).uniform(-0.2, 1.2, size=(200, 8)).astype(np.float32)
    inputs[:42] = data.x  # the training samples too
    with torch.no_grad():
        expected = net(torch.from_numpy(inputs)).numpy()
    got = np.concatenate([session.run(["action"], {"features": row[None, :]})[0] for row in inputs])
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-6)
    assert np.abs(expected).max() > 0.05, "a trained model, not zeros"


def test_fit_learns_a_steering_rule():
    # Sticks that depend on where the tag is, as the expert's do: forward when it is large,
    # left/yaw by which side of the image it is on.
    rng = np.random.default_rng(1)
    x = rng.uniform(0, 1, size=(600, 8)).astype(np.float32)
    centre = x[:, 0::2].mean(axis=1) - 0.5
    y = np.stack([np.sign(x[:, 1] - 0.5), -np.sign(centre), -np.sign(centre)], axis=1).astype(np.float32) * 0.5
    _, first = model.fit(x, y, model.FitSettings(epochs=1, batch=64, seed=3))
    _, last = model.fit(x, y, model.FitSettings(epochs=200, batch=64, seed=3))
    assert last < first / 3, (first, last)


def test_same_seed_same_model_other_seed_other_model(tmp_path):
    data = dataset.training_set(exports(tmp_path), features=8, gain=0.5)
    a, _ = model.fit(data.x, data.y, SETTINGS)
    b, _ = model.fit(data.x, data.y, SETTINGS)
    c, _ = model.fit(data.x, data.y, model.FitSettings(epochs=40, lr=3e-3, batch=16, seed=4))
    for pa, pb in zip(a.parameters(), b.parameters()):
        assert torch.equal(pa, pb)
    assert not all(torch.equal(pa, pc) for pa, pc in zip(a.parameters(), c.parameters()))
    # And the files, byte for byte: the model id (a hash of the file) is reproducible.
    one, two = tmp_path / "1" / "m.onnx", tmp_path / "2" / "m.onnx"
    fitting.train_and_export(exports(tmp_path), one, SETTINGS)
    fitting.train_and_export(exports(tmp_path), two, SETTINGS)
    assert one.read_bytes() == two.read_bytes()


def test_metadata_has_the_contract_and_the_provenance(tmp_path):
    out = tmp_path / "policy.onnx"
    trained = fitting.train_and_export(exports(tmp_path), out, SETTINGS)
    meta = onnx_export.metadata(out)
    # Exactly what the policy operator declares by default (operators/policy/src/contract.rs).
    assert json.loads(meta["hitl.contract"]) == {
        "input": {"name": "features", "shape": [1, 8]},
        "output": {"name": "action", "shape": [1, 3]},
    }
    training = json.loads(meta["hitl.training"])
    assert training["flows"] == ["sim-collect"]
    assert training["runs"] == ["2026-12-15T00-00-00Z-sim-collect"]
    assert training["episodes"] == 2 and training["human_samples"] == 42 == trained.samples
    assert training["demonstration_samples"] == 30 and training["intervention_samples"] == 12
    assert training["epochs"] == 40 and training["seed"] == 3
    assert abs(training["final_mse"] - trained.mse) < 1e-6
    assert not list(tmp_path.glob(".*.tmp")), "the temporary file is gone"
