"""The ``hitl-train`` command line: ``fit`` and ``loop``. Every error input can cause ends here as
one message and exit code 1, never a traceback (HITL_TRAIN_DEBUG=1 shows one for a bug)."""

import argparse
import os
import sys
import tempfile
import traceback
from pathlib import Path

from . import fitting, loop
from .errors import TrainError
from .flow_cli import HitlFlow
from .log import log
from .settings import FitSettings

FIT_EXAMPLES = """\
DATA is a run directory (as the recorder writes it), a directory of runs, or an .npz made by
`hitl-flow export`. Run directories are exported with hitl-flow (found through $HITL_FLOW_BIN,
PATH, or this checkout's target/release or target/debug). The samples are the ticks the human
controlled with a valid observation: whole demonstration episodes and the intervention segments
of rollouts. The model is the thesis's MLP (8 -> 16 -> 8 -> 3, ELU, MSE, Adam; §5.2.6), trained
from scratch with a fixed seed, exported to ONNX with its contract (hitl.contract) and what it
was trained on (hitl.training) in the metadata. Runs of several flows train together when they
observe the same values (demonstrations of sim-collect with interventions of sim-goto-tag);
--flow refuses data of any other flow.

examples:
  hitl-train fit dataflows/recordings/2026-12-15T01-29-56Z-sim-collect --out policies/goto-tag.onnx
  hitl-train fit runs/demos runs/hg-dagger --out model.onnx     # every run in both directories
  hitl-flow export runs/demos --out demos.npz && hitl-train fit demos.npz --out model.onnx
"""

LOOP_EXAMPLES = """\
The thesis's Algorithm 1 beside a running flow. Watches RUN_DIR's manifest.json; after each
episode that ended with an intervention and was saved, it retrains a fresh model on all human
data so far (the --data runs and this run's saved episodes), writes MODELS_DIR/model-NNNN.onnx
and hot-swaps it with `hitl-flow policy load FLOW/POLICY`. Stops when the run is complete
(the recorder stopped), after --max-retrains, or on Ctrl-C.

examples:
  hitl-train loop dataflows/recordings --wait --flow sim-goto-tag --data runs/demos &
  hitl-flow up dataflows/sim-goto-tag.yaml --episodes 20
  hitl-train loop dataflows/recordings/2026-12-15T01-29-56Z-sim-goto-tag --flow sim-goto-tag --max-retrains 5
"""


# The loop retrains while the flow flies: 100 epochs come within 0.004 of 400 epochs' training
# MSE on 470 to 8672 samples of sim-collect (measured) in a quarter of the time.
LOOP_EPOCHS = 100


def add_fit_settings(parser, epochs=FitSettings().epochs):
    group = parser.add_argument_group("training")
    defaults = FitSettings()
    arg = group.add_argument
    arg("--epochs", type=int, default=epochs, help="passes over the data (default %(default)s)")
    arg("--lr", type=float, default=defaults.lr, help="Adam's learning rate (default %(default)s)")
    arg("--batch", type=int, default=defaults.batch, help="samples per step (default %(default)s)")
    arg("--seed", type=int, default=defaults.seed, help="initial weights and batch order (default %(default)s)")
    arg("--features", type=int, default=8,
        help="observation values the model takes, the first ones of the Features message "
             "(default %(default)s: the tag's 4 corners)")
    arg("--gain", type=float, default=0.5,
        help="targets are sgn(stick) * GAIN, the thesis's post-processing of human sticks (default %(default)s)")
    arg("--raw-targets", action="store_true", help="train on the sticks as they were, not quantised")


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(
        prog="hitl-train",
        description="Train hitl-flow policies from recordings (docs/training.md).",
    )
    commands = top.add_subparsers(dest="command", required=True, metavar="COMMAND")

    fit = commands.add_parser(
        "fit", help="train a policy on recorded human data and export it to ONNX",
        description="Train a policy on the human-controlled ticks of recorded runs.",
        epilog=FIT_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    fit.add_argument("data", nargs="+", metavar="DATA",
                     help="run directories, directories of runs, or .npz exports")
    fit.add_argument("--out", required=True, type=Path, help="the .onnx file to write")
    fit.add_argument("--flow", help="refuse data recorded from any other flow than this one")
    add_fit_settings(fit)

    watch = commands.add_parser(
        "loop",
        help="retrain after every intervention episode of a running flow and hot-swap the model",
        description="Human-in-the-loop policy learning (thesis Algorithm 1) on a running flow.",
        epilog=LOOP_EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    arg = watch.add_argument
    arg("run_dir", metavar="RUN_DIR", type=Path,
        help="the run directory the recorder is writing (with --wait: the directory runs appear in)")
    arg("--flow", required=True, help="the running flow's name; the run must be a recording of it")
    arg("--policy", default="policy", help="the policy operator to hot-swap (default %(default)s)")
    arg("--data", nargs="+", default=[], metavar="DATA",
        help="earlier runs, directories of runs or .npz exports (e.g. the demonstrations) whose human "
             "data every retrain also uses (every path up to the next option)")
    arg("--models-dir", type=Path, help="where model-NNNN.onnx go (default RUN_DIR/models)")
    arg("--max-retrains", type=int, default=0, metavar="N",
        help="stop after N retrains (default: when the run is complete)")
    arg("--wait", action="store_true",
        help="RUN_DIR is a recordings directory: wait for the next run of --flow to start in it")
    arg("--port", type=int,
        help="the flow's router port on 127.0.0.1, as `hitl-flow up --port` (default: $HITL_ROUTER_PORT, else 7450)")
    arg("--connect", metavar="ENDPOINT",
        help="reach the flow through this Zenoh endpoint, as `hitl-flow policy load --connect` (default: $HITL_CONNECT)")
    add_fit_settings(watch, epochs=LOOP_EPOCHS)
    return top


def fit_settings(args) -> FitSettings:
    for name in ("epochs", "batch", "features"):
        if getattr(args, name) < 1:
            raise TrainError(f"--{name} must be at least 1, not {getattr(args, name)}")
    if not args.lr > 0:
        raise TrainError(f"--lr must be positive, not {args.lr}")
    if not args.gain > 0:
        raise TrainError(f"--gain must be positive, not {args.gain} (--raw-targets trains on the sticks as they are)")
    return FitSettings(epochs=args.epochs, lr=args.lr, batch=args.batch, seed=args.seed)


def run_fit(args) -> int:
    settings = fit_settings(args)
    if args.out.suffix != ".onnx":
        raise TrainError(f"--out {args.out}: the model is written as ONNX; name it something.onnx")
    with tempfile.TemporaryDirectory(prefix="hitl-train-") as workdir:
        exports = fitting.load(args.data, HitlFlow, workdir, only_flow=args.flow)
        fitting.train_and_export(
            exports, args.out, settings, features=args.features, gain=None if args.raw_targets else args.gain
        )
    return 0


def run_loop(args) -> int:
    settings = loop.LoopSettings(
        run_dir=args.run_dir,
        flow=args.flow,
        policy=args.policy,
        data=args.data,
        models_dir=args.models_dir,
        max_retrains=args.max_retrains,
        wait=args.wait,
        fit=fit_settings(args),
        features=args.features,
        gain=None if args.raw_targets else args.gain,
    )
    if args.max_retrains < 0:
        raise TrainError(f"--max-retrains must be 0 (no limit) or more, not {args.max_retrains}")
    remote = (["--port", str(args.port)] if args.port is not None else []) + (
        ["--connect", args.connect] if args.connect else []
    )
    loop.handle_sigterm()
    # Training shares the machine with the flow it watches: the flow's operators come first.
    os.nice(loop.NICENESS)
    return loop.Loop(settings, HitlFlow(remote=remote)).run()


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    try:
        return run_fit(args) if args.command == "fit" else run_loop(args)
    except TrainError as e:
        log(f"error: {e}")
        return 1
    except KeyboardInterrupt:
        log("stopped")
        return 130
    except Exception as e:  # a bug, not bad input: say so briefly, the traceback on request
        if os.environ.get("HITL_TRAIN_DEBUG"):
            traceback.print_exc()
        log(f"internal error ({type(e).__name__}: {e}); HITL_TRAIN_DEBUG=1 shows where")
        return 1


if __name__ == "__main__":
    sys.exit(main())
