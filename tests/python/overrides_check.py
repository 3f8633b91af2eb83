"""Reads an episode file written under `up --set` with the independent `mcap` package and checks
that its metadata carries the params the run flew with and the overrides that made them.

Usage: overrides_check.py FILE.mcap RECORDER_DIR SEED
"""

import json
import sys

from mcap.reader import make_reader


def main() -> int:
    path, recorder_dir, seed = sys.argv[1], sys.argv[2], int(sys.argv[3])
    with open(path, "rb") as f:
        metadata = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    params = {op: json.loads(text) for op, text in metadata["hitl.params"].items()}
    problems = []
    if params["recorder"].get("dir") != recorder_dir:
        problems.append(f"recorder params {params['recorder']}, not dir {recorder_dir}")
    if params["sim"].get("seed") != seed:
        problems.append(f"sim params {params['sim']}, not seed {seed}")
    overrides = metadata["hitl.run"].get("overrides", "").splitlines()
    wanted = [f"--set recorder.dir={recorder_dir}", f"--set sim.seed={seed}"]
    if overrides != wanted:
        problems.append(f"hitl.run overrides {overrides}, not {wanted}")
    for problem in problems:
        print(f"{path}: {problem}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
