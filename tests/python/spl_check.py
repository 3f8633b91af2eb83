"""SPL and completion of a recorded run, computed independently of hitl-flow (tests/metrics.rs).

Reads the run's manifest and every judged episode's MCAP file with the Python `mcap` package:
the sim's ground-truth poses give the flown path p and the straight line l from the first pose
to the last; SPL is the mean of S * l / max(p, l) over the episodes the task judged. Prints one
JSON line: {"judged": N, "successes": K, "spl": X}.
"""

import json
import math
import sys
from pathlib import Path

from mcap.reader import make_reader


def flown(path: Path):
    positions = []
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            if channel.metadata.get("hitl.type") == "Pose" and channel.topic.endswith("/pose"):
                positions.append(json.loads(message.data)["position_m"])
    if not positions:
        return None
    length = sum(math.dist(a, b) for a, b in zip(positions, positions[1:]))
    return length, math.dist(positions[0], positions[-1])


def main(run: Path) -> None:
    manifest = json.loads((run / "manifest.json").read_text())
    judged = [e for e in manifest["episodes"] if e["end"] == "ended" and e["outcome"] not in ("aborted", "running")]
    terms = []
    for episode in judged:
        result = flown(run / episode["file"])
        if result is None:
            continue
        path_m, straight_m = result
        longest = max(path_m, straight_m)
        success = episode["outcome"] == "success"
        terms.append(straight_m / longest if success and longest > 0 else 0.0)
    print(json.dumps({
        "judged": len(judged),
        "successes": sum(e["outcome"] == "success" for e in judged),
        "spl": sum(terms) / len(terms) if terms else None,
    }))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
