"""``hitl-train loop``: the thesis's Algorithm 1 beside a running flow.

It watches the run's ``manifest.json`` (the recorder rewrites it atomically whenever an episode
starts, ends or is saved; it is read every ``POLL_S``) and logs every event.
After each saved episode with an intervention it retrains a fresh MLP on all human data so far —
the ``--data`` runs plus this run's saved episodes — writes ``model-NNNN.onnx`` and hot-swaps it
with ``hitl-flow policy load``. Training runs on a worker thread, so episodes that end meanwhile
are still noticed and logged; they are covered together by the next retrain. The process runs
at niceness ``NICENESS`` so the flow it watches keeps the CPU it needs.
"""

import signal
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from . import decide, fitting, runs
from .errors import Stopped, TrainError
from .log import log

POLL_S = 0.1
# The loop's niceness: retraining (a CPU core for seconds) yields to the flow's operators.
NICENESS = 5


class ManifestWatch:
    """The manifest, parsed again whenever its content changed. The recorder replaces it by a
    rename, so a read never sees half a file; comparing bytes (a few tens of kB from the page
    cache) rather than mtimes misses no rewrite, however close two come."""

    def __init__(self, path: Path):
        self.path = path
        self.content = None

    def poll(self):
        try:
            content = self.path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError as e:
            raise TrainError(f"cannot read {self.path}: {e.strerror or e}") from None
        if content == self.content:
            return None
        manifest = runs.parse_manifest(self.path, content)
        self.content = content
        return manifest


@dataclass
class LoopSettings:
    run_dir: Path
    flow: str
    policy: str
    data: list
    models_dir: Path
    max_retrains: int
    wait: bool
    fit: object  # model.FitSettings
    features: int = 8
    gain: float = 0.5


def listing(directory: Path) -> set:
    return set(directory.iterdir()) if directory.is_dir() else set()


def wait_for_run(directory: Path, flow: str, stop, before: set) -> Path:
    """The next run of ``flow`` to appear in the recordings directory ``directory``: one that is
    not among ``before`` (listed when the loop started)."""
    before = set(before)
    log(f"waiting for the next run of flow '{flow}' to start in {directory}")
    while not stop.is_set():
        if directory.is_dir():
            for candidate in sorted(set(directory.iterdir()) - before):
                manifest_path = candidate / runs.MANIFEST
                if manifest_path.is_file():
                    if runs.read_manifest(candidate)["flow"] == flow:
                        log(f"run {candidate.name} started")
                        return candidate
                    log(f"run {candidate.name} is of another flow; still waiting for one of '{flow}'")
                    before.add(candidate)
        time.sleep(POLL_S)
    raise KeyboardInterrupt


def resolve_run(settings: LoopSettings, stop, before: set) -> Path:
    run_dir = settings.run_dir
    if (run_dir / runs.MANIFEST).is_file():
        return run_dir
    if settings.wait:
        return wait_for_run(run_dir, settings.flow, stop, before)
    runs.expand(run_dir)  # the precise error: missing, empty, or not a run
    raise TrainError(
        f"{run_dir} is a directory of runs, not one run: name the run directory, or pass --wait to "
        "wait for the next run to start in it"
    )


class Loop:
    def __init__(self, settings: LoopSettings, flow_cli):
        self.settings = settings
        self.flow_cli = flow_cli
        self.stop = threading.Event()
        self.latest = None  # the newest manifest read; the worker reads it, the main thread replaces it
        self.retrains = 0
        self.attempts = 0
        self.base = []
        self.run_dir = None
        # This run's episodes exported so far (each retrain exports only the newly saved ones,
        # so its cost does not grow with the run) and their files.
        self.run_exports = []
        self.exported_files = set()

    def run(self) -> int:
        s = self.settings
        # Runs that start while the --data runs are exported are new runs too.
        before = listing(s.run_dir)
        with tempfile.TemporaryDirectory(prefix="hitl-train-") as workdir, ThreadPoolExecutor(
            max_workers=1, thread_name_prefix="hitl-train-fit"
        ) as worker:
            # PyTorch takes seconds to import: the worker does it first, while this thread exports
            # the --data runs and starts watching; the first retrain queues behind it.
            warming = worker.submit(fitting.preload)
            try:
                if s.data:
                    self.base = fitting.load(s.data, lambda: self.flow_cli, workdir)
                self.run_dir = resolve_run(s, self.stop, before)
                self._check_flow(runs.read_manifest(self.run_dir))
                return self._watch(worker, warming, Path(workdir))
            except KeyboardInterrupt:
                self.stop.set()
                log(f"interrupted after {self.retrains} retrain(s)")
                raise

    def _watch(self, worker, warming, workdir: Path) -> int:
        """Reads the manifest every POLL_S, logs its events, hands retrains to the worker."""
        s = self.settings
        models_dir = s.models_dir or self.run_dir / "models"
        log(f"watching {self.run_dir} (flow '{s.flow}'); models go to {models_dir}, hot-swapped into {s.flow}/{s.policy}")
        watch = ManifestWatch(self.run_dir / runs.MANIFEST)
        handled, pending, future = set(), [], warming
        while True:
            manifest = watch.poll()
            if manifest is not None:
                self._check_flow(manifest)
                for line in decide.events(self.latest, manifest):
                    log(line)
                decision = decide.decide(manifest, handled)
                handled.update(k for k, _ in decision.retrain_for)
                pending += [eid for _, eid in decision.retrain_for]
                self.latest = manifest
            if future is not None and future.done():
                if future is warming:
                    future.result()  # an import error surfaces here
                else:
                    self._report(future)
                future = None
                if s.max_retrains and self.retrains >= s.max_retrains:
                    log(f"stopping after {self.retrains} retrain(s) (--max-retrains)")
                    return 0
            if future is None and pending:
                future = worker.submit(self._retrain, pending, self.latest, workdir, models_dir)
                pending = []
            if self.latest is not None and self.latest.get("complete") and future is None and not pending:
                log(f"done: {self.retrains} retrain(s)")
                return 0
            time.sleep(POLL_S)

    def _check_flow(self, manifest):
        if manifest["flow"] != self.settings.flow:
            raise TrainError(
                f"{self.run_dir} is a recording of flow '{manifest['flow']}', not --flow '{self.settings.flow}': "
                "watch a run of the flow whose policy the loop swaps"
            )

    def _retrain(self, episodes, manifest, workdir: Path, models_dir: Path):
        """Worker thread: export this run's saved episodes, train from scratch, hot-swap."""
        s = self.settings
        self.attempts += 1
        number = self.attempts
        which = ", ".join(map(str, episodes))
        started = time.monotonic()
        log(f"retrain {number}: after episode {which}, from scratch on all human data so far")
        snapshot = runs.saved_snapshot(self.run_dir, manifest, workdir / f"snapshot-{number}", skip=self.exported_files)
        if snapshot is not None:
            self.run_exports.append(fitting.export_runs(self.flow_cli, [snapshot], workdir, label=str(self.run_dir)))
            self.exported_files.update(e["file"] for e in runs.saved_episodes(manifest))
        out = models_dir / f"model-{number:04d}.onnx"
        trained = fitting.train_and_export(
            [*self.base, *self.run_exports],
            out,
            s.fit,
            features=s.features,
            gain=s.gain,
            name=f"{s.flow}-{out.stem}",
            should_stop=self.stop.is_set,
        )
        took = f"{time.monotonic() - started:.0f} s"
        if self.latest is not None and self.latest.get("complete"):
            return number, which, trained, took, None, "the run is complete, so it is not loaded"
        loaded, model_id, said = self.flow_cli.policy_load(f"{s.flow}/{s.policy}", trained.path)
        return number, which, trained, took, model_id if loaded else None, said

    def _report(self, future):
        try:
            number, which, trained, took, model_id, said = future.result()
        except Stopped:
            return
        except TrainError as e:
            log(f"retrain failed, the flow keeps its model: {e}")
            return
        self.retrains += 1
        s = self.settings
        head = f"retrain {number} (episode {which}): {trained.samples} samples, {trained.episodes} episodes, {took}"
        if model_id:
            log(f"{head}, model {model_id} ({trained.path.name}) loaded into {s.flow}/{s.policy}")
        else:
            log(f"{head}, {trained.path} not loaded: {said}")


def handle_sigterm():
    """SIGTERM stops the loop as Ctrl-C does (a supervisor's stop, not a crash)."""

    def raise_interrupt(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, raise_interrupt)
