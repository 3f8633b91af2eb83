"""Stamps and paces a recorded trace: the first sample is stamped at the start, each later one
by its `t_s` offset from the first; with `pace` it is sent when that offset has passed."""

import math
import time
from typing import Callable, Iterable, Iterator, NamedTuple, Optional, Union

from hitl_flow import info, now_ns, sleep_while

from sample import Item, Reject, Sample

# A recording longer than a day is not a gaze trace; a t_s that far off is a broken row, and
# pacing by it would sleep for ever.
MAX_SPAN_S = 86400.0


class Row(NamedTuple):
    t_s: float
    x: float
    y: float
    valid: bool
    confidence: Optional[float]


def replay(rows: Iterable[Union[Row, Reject]], pace: bool, running: Callable[[], bool], what: str) -> Iterator[Item]:
    start_ns, start = now_ns(), time.monotonic()
    first = last = None
    count = 0
    for row in rows:
        if not running():
            return
        if isinstance(row, Reject):
            yield row
            continue
        if not math.isfinite(row.t_s):
            yield Reject(f"t_s is {row.t_s}")
            continue
        if first is None:
            first = last = row.t_s
        offset = row.t_s - first
        if row.t_s < last:
            yield Reject(f"t_s {row.t_s:g} goes back from {last:g}")
            continue
        if offset > MAX_SPAN_S:
            yield Reject(f"t_s {row.t_s:g} is over a day after the first, {first:g}")
            continue
        last = row.t_s
        if pace:
            sleep_while(start + offset - time.monotonic(), running)
            if not running():
                return
        count += 1
        yield Sample(start_ns + round(offset * 1e9), row.x, row.y, row.valid, row.confidence)
    info(f"end of {what} after {count} samples: stopping")
