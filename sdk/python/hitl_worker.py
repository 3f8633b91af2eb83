"""The Python half of hitl_sdk::worker: a process an operator drives over pipes. One JSON request
per line on stdin, one JSON reply per line on stdout, raw bytes after a reply that announces them
(`"bytes": n`). Import this module first: it takes the real stdout for the protocol and sends
everything else written there (native libraries' banners, stray prints) nowhere. Log with
`line()`, on stderr, which the operator passes on to the flow's log under its name.

A worker script calls `serve(name, load)`: `load()` imports the library and returns the engine
class (an ImportError is answered as `missing`, which the operator words with its setup hint);
`Engine(init_request, line)` is made on `init` and answers with `describe()`; every other request
goes to `engine.handle(request)`, which returns a reply dict or (reply, payload bytes)."""

import contextlib
import json
import os
import signal
import sys
import traceback

PROTOCOL = os.fdopen(os.dup(1), "wb", buffering=0)
os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
sys.stdout = open(os.devnull, "w")

_name = "worker"


def line(level: str, message: str) -> None:
    """One log line in the operators' format: the launcher prefixes the operator's name."""
    print(f"{level:>5} {_name}: {message}", file=sys.stderr, flush=True)


def reply(obj: dict, payload: bytes = b"") -> None:
    # A NaN is no JSON: refused here (ValueError), said as an error, never sent as `NaN`.
    PROTOCOL.write(json.dumps(obj, separators=(",", ":"), allow_nan=False).encode() + b"\n" + payload)


@contextlib.contextmanager
def stderr_away():
    """Native libraries that print on stderr what says nothing to a person reading a flow's log
    (pybullet's build time as it loads, Olympe's module registry): stderr, at the file descriptor,
    goes nowhere while they load."""
    saved = os.dup(2)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 2)
    os.close(devnull)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def leave_real_time() -> None:
    """An operator on the control path runs at real-time priority, and its processes inherit it;
    long compute (drawing, decoding video) must not run there, or it starves the loops that are."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (AttributeError, OSError):
        pass


def die_with_the_operator() -> None:
    """SIGKILL when the operator's thread that started this process dies, however it dies: a
    library stuck in C code would otherwise never read the end of its stdin."""
    try:
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        return
    if os.getppid() == 1:  # the operator was gone before the line above
        os._exit(1)


def serve(name: str, load) -> int:
    global _name
    _name = name
    # The operator ends this process by closing its stdin, once the vehicle is safe: a Ctrl-C or
    # `up`'s stop, which reach the operator's whole process group, must not end it mid-landing.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    die_with_the_operator()
    try:
        engine_class = load()
    except ImportError as failure:
        # Said once, here, in words the operator repeats: the venv is missing or incomplete.
        reply({"error": f"cannot import {failure.name or failure}: {failure}", "missing": True})
        return 1
    engine = None
    for raw in sys.stdin.buffer:
        try:
            request = json.loads(raw)
            op = request.get("op")
            if op == "init":
                engine = engine_class(request, line)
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
    close = getattr(engine, "close", None)
    if close is not None:
        close()
    return 0
