"""What every source yields: a sample in the source's own units, or a reject."""

import math
from typing import NamedTuple, Optional, Sequence, Union


class Sample(NamedTuple):
    stamp_ns: int  # on the SDK's clock (hitl_flow.now_ns)
    x: float  # in the source's units; NaN when the tracker saw no eye
    y: float
    valid: bool  # what the device says (a CSV's `valid` column); finiteness is checked later
    confidence: Optional[float]  # None: the device gives none


class Reject(NamedTuple):
    """Input that is not a sample at all (a row without its columns, a stamp at 1e30 s): dropped and
    counted, never published."""

    reason: str


Item = Union[Sample, Reject]


# A device stamp further than this from our clock (after converting it) is not believed.
MAX_AHEAD_NS, MAX_AGE_NS = 1_000_000_000, 60_000_000_000


def implausible(stamp_ns: int, now_ns: int) -> Optional[Reject]:
    """A reject for a device stamp in the future or a minute old, else None."""
    if now_ns - MAX_AGE_NS <= stamp_ns <= now_ns + MAX_AHEAD_NS:
        return None
    return Reject(f"time stamp {(stamp_ns - now_ns) / 1e9:+.3f} s from now")


def number(value: object) -> float:
    """A float from whatever a device sent (float, int, numpy scalar, text); NaN when it is none."""
    if isinstance(value, bool):
        return math.nan
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return math.nan


def from_channels(stamp_ns: int, values: Sequence[object]) -> Item:
    """A sample from a stream's channels: x, y and optionally confidence (LSL, XDF)."""
    if len(values) not in (2, 3):
        return Reject(f"{len(values)} channels, not 2 (x, y) or 3 (x, y, confidence)")
    confidence = number(values[2]) if len(values) == 3 else None
    return Sample(stamp_ns, number(values[0]), number(values[1]), True, confidence)
