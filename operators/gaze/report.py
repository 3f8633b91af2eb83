"""The error a source cannot start with, and one log line per change of a link's state. The log
lines themselves and the retry backoff are the SDK's (`hitl_flow.info`, `warn`, `error`,
`Backoff`)."""

import sys
from typing import Callable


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
