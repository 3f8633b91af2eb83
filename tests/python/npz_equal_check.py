"""Two NPZ files hold the same arrays: the same names, dtypes, shapes and values (NaN equal to
NaN). tests/old_recordings.rs runs it on the export today's build makes of a fixture recording
and the export the release that recorded it made.

    npz_equal_check.py EXPECTED.npz GOT.npz

Prints one line; exits non-zero naming every difference.
"""

import sys

import numpy as np


def differences(expected, got):
    found = []
    for name in sorted(set(expected.files) | set(got.files)):
        if name not in got.files:
            found.append(f"{name}: missing")
            continue
        if name not in expected.files:
            found.append(f"{name}: not in the expected file")
            continue
        e, g = expected[name], got[name]
        if e.dtype != g.dtype or e.shape != g.shape:
            found.append(f"{name}: {g.dtype}{g.shape}, expected {e.dtype}{e.shape}")
        elif e.dtype.kind == "f":
            if not np.array_equal(e, g, equal_nan=True):
                found.append(f"{name}: values differ")
        elif not np.array_equal(e, g):
            found.append(f"{name}: values differ")
    return found


def main() -> int:
    with np.load(sys.argv[1], allow_pickle=False) as expected, np.load(sys.argv[2], allow_pickle=False) as got:
        found = differences(expected, got)
        count = len(expected.files)
    for difference in found:
        print(f"npz_equal_check: {difference}", file=sys.stderr)
    print(f"npz_equal_check: {count} arrays, {len(found)} differences")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
