"""Log lines in the Rust operators' format (`ERROR …`, ` WARN …`, ` INFO …`), which the launcher
prefixes with the operator's name; the error a source cannot start with; the backoff every network
source retries with."""

import sys
import time
from typing import Callable


def line(level: str, message: str) -> None:
    print(f"{level:>5} {message}", file=sys.stderr, flush=True)


def info(message: str) -> None:
    line("INFO", message)


def warn(message: str) -> None:
    line("WARN", message)


def error(message: str) -> None:
    line("ERROR", message)


class SetupError(RuntimeError):
    """A source that cannot start (a file or package absent): one ERROR line, exit 1."""


def missing(package: str, scheme: str) -> SetupError:
    """The error for a source whose package this Python lacks, with the pin to install."""
    return SetupError(
        f"{scheme} needs {package}, which {sys.executable} lacks: {sys.executable} -m pip install "
        f"{package} (pinned in python/requirements.txt)"
    )


class State:
    """One line per change of a link's state, never one per retry."""

    def __init__(self) -> None:
        self.current = None

    def enter(self, state: str, say: Callable[[str], None], message: str) -> None:
        if state != self.current:
            self.current = state
            say(message)


class Backoff:
    """0.25 s, doubling up to 5 s; reset once the source answers (as the mavlink operator's link)."""

    FIRST_S, MAX_S = 0.25, 5.0

    def __init__(self) -> None:
        self.next_s = self.FIRST_S

    def reset(self) -> None:
        self.next_s = self.FIRST_S

    def wait(self, running: Callable[[], bool]) -> None:
        sleep(self.next_s, running)
        self.next_s = min(self.next_s * 2, self.MAX_S)


def sleep(seconds: float, running: Callable[[], bool]) -> None:
    """Sleeps in short slices so that a shutdown is obeyed within 50 ms."""
    deadline = time.monotonic() + seconds
    while running():
        left = deadline - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, 0.05))
