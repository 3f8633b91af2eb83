"""Removes stale builds from a cargo target directory that CI reuses between runs.

Every change to a crate (or to what it depends on) leaves its previous build behind under
`<target>/<profile>/deps` with another hash, so a cache reused by run after run grows without
bound: it reached 64 GB and filled the disk, and the next run failed installing Python packages
("No space left on device"). For each artifact stem (`libhitl_sdk`, `failsafe`, ...) this keeps
the files of its newest hash and deletes the others. A stem built twice on purpose (one crate
with two feature sets) is rebuilt once more by the next build: slower, never wrong.

Usage: prune_target.py TARGET_DIR [--below-free-gb N]: prunes only when the file system holding
TARGET_DIR has less than N GB free (default 30), so a healthy cache is left alone.
"""

import argparse
import os
import re
import shutil
import sys
from collections import defaultdict

ARTIFACT = re.compile(r"^(?P<stem>.+)-(?P<hash>[0-9a-f]{16})(?P<ext>\..*)?$")


def newest_mtime(paths):
    return max(os.lstat(p).st_mtime for p in paths)


def prune(deps: str) -> tuple[int, int]:
    """Deletes all but the newest hash of each stem in ``deps``; returns (files, bytes)."""
    by_stem = defaultdict(lambda: defaultdict(list))
    for name in os.listdir(deps):
        match = ARTIFACT.match(name)
        if match:
            by_stem[match["stem"]][match["hash"]].append(os.path.join(deps, name))
    files = freed = 0
    for hashes in by_stem.values():
        if len(hashes) < 2:
            continue
        keep = max(hashes, key=lambda h: newest_mtime(hashes[h]))
        for digest, paths in hashes.items():
            if digest == keep:
                continue
            for path in paths:
                try:
                    size = os.lstat(path).st_size
                    if os.path.isdir(path) and not os.path.islink(path):
                        shutil.rmtree(path)
                    else:
                        os.remove(path)
                except OSError:
                    continue
                files += 1
                freed += size
    return files, freed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("target")
    parser.add_argument("--below-free-gb", type=float, default=30.0)
    args = parser.parse_args()
    if not os.path.isdir(args.target):
        return 0  # nothing cached yet
    free_gb = shutil.disk_usage(args.target).free / 1e9
    if free_gb >= args.below_free_gb:
        return 0
    total_files = total_bytes = 0
    for profile in sorted(os.listdir(args.target)):
        deps = os.path.join(args.target, profile, "deps")
        if os.path.isdir(deps):
            files, freed = prune(deps)
            total_files += files
            total_bytes += freed
    print(
        f"prune-target: {free_gb:.1f} GB free, removed {total_files} stale build files "
        f"({total_bytes / 1e9:.1f} GB) from {args.target}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
