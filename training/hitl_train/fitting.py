"""From data to a model file: run directories exported with ``hitl-flow export`` (or .npz exports
given as they are) → the human samples → a freshly trained MLP → ONNX. ``hitl-train fit`` runs it
once; the loop runs it after every intervention episode."""

import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from . import dataset, runs
from .errors import TrainError
from .log import log


@dataclass
class Trained:
    path: Path
    samples: int
    episodes: int
    mse: float


def split_data(data) -> tuple:
    """DATA arguments as (run directories, .npz files); a directory of runs counts as its runs."""
    run_dirs, files = [], []
    for item in data:
        path = Path(item)
        if path.suffix == ".npz" and not path.is_dir():
            if not path.is_file():
                raise TrainError(f"{path}: no such file")
            files.append(path)
        else:
            run_dirs += runs.expand(path)
    return run_dirs, files


def export_runs(flow_cli, run_dirs, workdir, label=None) -> dataset.Export:
    """Run directories of one flow in one ``hitl-flow export``."""
    out = Path(tempfile.mkstemp(suffix=".npz", dir=workdir)[1])
    log(f"exporting {len(run_dirs)} run(s) with hitl-flow export: {', '.join(str(r) for r in run_dirs)}")
    flow_cli.export(run_dirs, out)
    export = dataset.load_export(out)
    export.label = label or ", ".join(str(r) for r in run_dirs)
    return export


def load(data, flow_cli_factory, workdir, only_flow=None) -> list:
    """Every DATA argument as exports, one per flow of the run directories (their manifests
    checked before any export runs) and one per .npz. ``flow_cli_factory`` is called only when
    a run directory needs exporting. With ``only_flow``, data of another flow is an error."""
    run_dirs, files = split_data(data)
    groups = runs.by_flow(run_dirs, only_flow)
    exports = [dataset.load_export(f) for f in files]
    for export in exports:
        if only_flow is not None and export.flow != only_flow:
            raise TrainError(f"{export.path} is an export of flow '{export.flow}', not --flow '{only_flow}'")
    if groups:
        flow_cli = flow_cli_factory()
        exports = [export_runs(flow_cli, group, workdir) for group in groups.values()] + exports
    return exports


def preload() -> None:
    """Imports PyTorch now (seconds), so the loop's first retrain does not wait for it."""
    started = time.monotonic()
    from . import model, onnx_export  # noqa: F401

    log(f"PyTorch ready ({time.monotonic() - started:.1f} s)")


def train_and_export(exports, out, settings, features=8, gain=0.5, name=None, should_stop=None):
    """Fits the MLP on the exports' human samples and writes it to ``out``; logs what it used."""
    data = dataset.training_set(exports, features, gain)
    # PyTorch takes seconds to import: only once there is something to train.
    from . import model, onnx_export

    net = model.mlp(data.x.shape[1], data.y.shape[1])
    log(
        f"{len(data.x)} human samples from {data.episodes} episode(s) of {len(set(data.runs))} run(s) "
        f"of flow{'s' if len(data.flows) > 1 else ''} {', '.join(repr(f) for f in data.flows)} "
        f"({data.demonstration_samples} in demonstrations, "
        f"{data.intervention_samples} in interventions)"
    )
    if data.skipped_non_finite:
        log(f"warning: {data.skipped_non_finite} human tick(s) with NaN or infinite values left out")
    if len(data.x) < model.parameter_count(net):
        log(
            f"warning: fewer samples ({len(data.x)}) than the model has parameters "
            f"({model.parameter_count(net)}): it will memorise them (thesis §5.2.6); record more episodes"
        )

    def progress(epoch, mse):
        log(f"epoch {epoch}/{settings.epochs}  mse {mse:.4f}")

    started = time.monotonic()
    net, mse = model.fit(data.x, data.y, settings, progress=progress, should_stop=should_stop)
    trained_s = time.monotonic() - started
    provenance = data.provenance()
    provenance.update(
        {
            "model": "mlp",
            "hidden": list(model.HIDDEN),
            "quantise_gain": gain,
            **asdict(settings),
            "final_mse": round(mse, 6),
        }
    )
    out = Path(out)
    onnx_export.export(net, out, provenance, name or out.stem)
    log(f"wrote {out} ({len(data.x)} samples, final mse {mse:.4f}, trained in {trained_s:.1f} s)")
    return Trained(path=out, samples=len(data.x), episodes=data.episodes, mse=mse)
