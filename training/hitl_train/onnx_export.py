"""A trained MLP to an ONNX file the policy operator accepts: input ``features`` [1, F], output
``action`` [1, 3], float32, and the contract stated in the metadata (``hitl.contract``), which the
operator compares with the one it declares on every load (operators/policy/src/contract.rs).

The training's provenance goes beside it in the metadata (``hitl.training``: flow, runs, episodes,
human samples, settings, final loss), so a model says what it was learned from wherever it is
copied. The file is written whole or not at all (a temporary file renamed into place), since a
policy operator's ``watch:`` directory may be reading it.
"""

import json
import os
import warnings
from pathlib import Path

import onnx
import torch

from .errors import TrainError

CONTRACT_KEY = "hitl.contract"
TRAINING_KEY = "hitl.training"
OPSET = 17


def contract(features: int, actions: int) -> dict:
    return {
        "input": {"name": "features", "shape": [1, features]},
        "output": {"name": "action", "shape": [1, actions]},
    }


def export(net: torch.nn.Module, path, provenance: dict, name: str) -> None:
    path = Path(path)
    features = net[0].in_features
    actions = net[-1].out_features
    temporary = path.with_name(f".{path.name}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with warnings.catch_warnings():
            # The TorchScript exporter is deprecated in favour of torch.export, which takes ~5 s
            # and prints a page for this five-layer graph; the old one is exact and instant here.
            warnings.simplefilter("ignore", DeprecationWarning)
            torch.onnx.export(
                net,
                (torch.zeros(1, features),),
                str(temporary),
                input_names=["features"],
                output_names=["action"],
                opset_version=OPSET,
                dynamo=False,
            )
        model = onnx.load(str(temporary))
        model.graph.name = name
        onnx.helper.set_model_props(
            model,
            {CONTRACT_KEY: json.dumps(contract(features, actions)), TRAINING_KEY: json.dumps(provenance)},
        )
        onnx.checker.check_model(model)
        onnx.save(model, str(temporary))
        os.replace(temporary, path)
    except OSError as e:
        raise TrainError(f"cannot write the model {path}: {e.strerror or e}") from None
    finally:
        temporary.unlink(missing_ok=True)


def metadata(path) -> dict:
    """The model's metadata_props as a dict (what ``onnx`` reads back; tests and ``fit`` use it)."""
    return {p.key: p.value for p in onnx.load(str(path)).metadata_props}
