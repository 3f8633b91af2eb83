"""The sim's PyFlyt engine, one role per process: `physics` (a PyFlyt QuadX in the world's boxes)
or `camera` (the world drawn by pybullet from the pose the sim hands it). The Rust sim starts
both with `.venv-pyflyt/bin/python worker.py ROLE`, sends one JSON request per line on stdin and
reads one JSON reply per line on stdout (a camera frame follows its reply as raw bytes). Everything
else — commands, the watchdog, the e-stop, episodes, collisions, what is published — stays in
the sim (docs/devices/pyflyt.md), so this file only steps and draws.

Usage: worker.py physics|camera"""

import json
import os
import signal
import sys
import traceback

from quiet import stderr_away

# pybullet and PyFlyt print banners and cursor codes to stdout, from C and Python alike: the
# protocol owns the real stdout, and the rest goes nowhere. What matters is logged on stderr,
# which the sim passes on to the flow's log.
PROTOCOL = os.fdopen(os.dup(1), "wb", buffering=0)
os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
sys.stdout = open(os.devnull, "w")


def line(level: str, message: str) -> None:
    """One log line in the operators' format: the launcher prefixes the sim's name."""
    print(f"{level:>5} pyflyt: {message}", file=sys.stderr, flush=True)


def reply(obj: dict, payload: bytes = b"") -> None:
    # A NaN is no JSON: refused here (ValueError), said as an error, never sent as `NaN`.
    PROTOCOL.write(json.dumps(obj, separators=(",", ":"), allow_nan=False).encode() + b"\n" + payload)


def die_with_the_sim() -> None:
    """SIGKILL when the sim's thread that started this process dies, however it dies: an engine
    stuck in C code would otherwise never read the end of its stdin."""
    try:
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:  # the sim was gone before the line above
        os._exit(1)


def serve(role: str) -> int:
    # The sim ends this process by closing its stdin, after the vehicle has landed: a Ctrl-C or
    # `up`'s stop, which reach the sim's whole process group, must not end physics mid-landing.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    die_with_the_sim()
    if role == "camera":
        # The sim runs at real-time priority for its commands; drawing is long compute.
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except (AttributeError, OSError):
            pass
    if role not in ("physics", "camera"):
        line("ERROR", f"unknown role {role!r}: expected physics or camera")
        return 2
    try:
        with stderr_away():
            if role == "physics":
                from physics import Physics as Engine
            else:
                from camera import Camera as Engine
    except ImportError as failure:
        # Said once, here, in words the sim repeats: the venv is missing or incomplete.
        reply({"error": f"cannot import {failure.name or failure}: {failure}", "missing": True})
        return 1
    engine = None
    for raw in sys.stdin.buffer:
        try:
            request = json.loads(raw)
            op = request.get("op")
            if op == "init":
                engine = Engine(request, line)
                reply({"ok": True, **engine.describe()})
            elif engine is None:
                reply({"error": f"{op!r} before init"})
            else:
                answer = engine.handle(request)
                if isinstance(answer, tuple):
                    reply(answer[0], answer[1])
                else:
                    reply(answer)
        except (ValueError, KeyError, TypeError) as failure:  # a bad request: its answer
            reply({"error": f"{type(failure).__name__}: {failure}"})
        except Exception as failure:  # the engine failed: the answer, and the trace for the log
            reply({"error": f"{type(failure).__name__}: {failure}"})
            traceback.print_exc(file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(serve(sys.argv[1] if len(sys.argv) > 1 else ""))
