"""The ``hitl-flow`` command line, which hitl-train drives for what only it does: reading
recordings (``hitl-flow export``) and hot-swapping a running policy (``hitl-flow policy load``).

The binary is found in this order, and a log line says which: ``$HITL_FLOW_BIN``; ``hitl-flow`` on
PATH; the newest of ``target/release`` and ``target/debug`` (or ``$CARGO_TARGET_DIR``) of the
checkout hitl-train is run from.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

from .errors import TrainError
from .log import log

BINARY = "hitl-flow"


def _checkouts():
    """Checkouts that may hold a build: above the working directory, and the one whose
    ``.venv-train`` link this command was started through."""
    starts = [Path.cwd(), Path(sys.argv[0]).absolute().parent]
    for start in starts:
        for directory in [start, *start.parents]:
            if (directory / "Cargo.toml").is_file() and (directory / "training" / "setup").is_file():
                yield directory
                break


def find_binary() -> Path:
    explicit = os.environ.get("HITL_FLOW_BIN")
    if explicit:
        path = Path(explicit)
        if not (path.is_file() and os.access(path, os.X_OK)):
            raise TrainError(f"HITL_FLOW_BIN={explicit} is not an executable file")
        log(f"using {path} ($HITL_FLOW_BIN)")
        return path
    on_path = shutil.which(BINARY)
    if on_path:
        log(f"using {on_path} (on PATH)")
        return Path(on_path)
    for checkout in _checkouts():
        target = Path(os.environ.get("CARGO_TARGET_DIR") or checkout / "target")
        builds = [target / profile / BINARY for profile in ("release", "debug")]
        builds = [b for b in builds if b.is_file() and os.access(b, os.X_OK)]
        if builds:
            newest = max(builds, key=lambda b: b.stat().st_mtime)
            log(f"using {newest} (the checkout's newest build)")
            return newest
    raise TrainError(
        "cannot find the hitl-flow binary: build it (`cargo build --release -p hitl-flow`), put it on "
        "PATH, or set HITL_FLOW_BIN to it"
    )


class HitlFlow:
    """Runs hitl-flow subcommands with one binary, found once."""

    def __init__(self, binary=None, remote=()):
        self.binary = Path(binary) if binary else find_binary()
        # --port / --connect for the commands that talk to a running flow (policy load); without
        # them hitl-flow reads HITL_ROUTER_PORT / HITL_CONNECT from the environment we pass on.
        self.remote = list(remote)

    def export(self, run_dirs, out: Path) -> None:
        """``hitl-flow export RUN_DIR... --out OUT``. Its warnings (a file cut short, messages that
        do not decode) are passed on once it is done; its error becomes a TrainError carrying
        its message."""
        command = [str(self.binary), "export", *map(str, run_dirs), "--out", str(out)]
        try:
            done = subprocess.run(command, capture_output=True, text=True)
        except OSError as e:
            raise TrainError(f"cannot run {self.binary}: {e}") from None
        said = done.stderr.strip()
        if done.returncode != 0:
            raise TrainError(
                f"hitl-flow export could not read {', '.join(map(str, run_dirs))}:\n{said or '(it said nothing)'}"
            )
        if said:
            print(said, file=sys.stderr, flush=True)
        for line in done.stdout.splitlines():
            log(f"hitl-flow {line}")

    def policy_load(self, target: str, model: Path, timeout_s: float = 30.0):
        """``hitl-flow policy load FLOW/OP MODEL``: (loaded, model id or None, what it said)."""
        command = [str(self.binary), "policy", "load", target, str(model), "--timeout", str(timeout_s), *self.remote]
        try:
            done = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s + 30)
        except (OSError, subprocess.TimeoutExpired) as e:
            return False, None, f"cannot run {self.binary} policy load: {e}"
        said = (done.stdout + done.stderr).strip()
        match = re.search(r": model (\S+) \(", said)
        return done.returncode == 0, match.group(1) if match else None, said
