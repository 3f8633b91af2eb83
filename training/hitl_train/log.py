"""One line per event on stderr, prefixed so it reads well among the flow's own log lines."""

import sys


def log(message: str) -> None:
    print(f"hitl-train: {message}", file=sys.stderr, flush=True)
