"""Turns source items into `Gaze` messages on `raw`, counting what was valid, invalid and rejected."""

import math

from hitl_flow import warn
from sample import Item, Reject
from screen import Mapping


class Publisher:
    def __init__(self, out, mapping: Mapping):
        self.out = out
        self.mapping = mapping
        self.valid = self.no_eye = self.outside = self.rejected = 0

    def take(self, item: Item) -> None:
        if isinstance(item, Reject):
            self.rejected += 1
            # As hitl_sdk::Rejects: the 1st, 2nd, 4th… time, so garbage at any rate cannot flood the log.
            if self.rejected & (self.rejected - 1) == 0:
                warn(f"dropped a sample, {item.reason} ({self.rejected} dropped so far)")
            return
        confidence = 1.0 if item.confidence is None else item.confidence
        seen = item.valid and all(math.isfinite(v) for v in (item.x, item.y)) and 0.0 <= confidence <= 1.0
        point = self.mapping.to_image(item.x, item.y) if seen else None
        if point is None:
            # Nothing non-finite may leave an operator: an invalid sample says so with zeros.
            self.out.send({"x": 0.0, "y": 0.0, "valid": False, "confidence": 0.0}, stamp_ns=item.stamp_ns)
            if seen:
                self.outside += 1
            else:
                self.no_eye += 1
            return
        self.valid += 1
        self.out.send({"x": point[0], "y": point[1], "valid": True, "confidence": confidence}, stamp_ns=item.stamp_ns)

    def summary(self) -> str:
        sent = self.valid + self.no_eye + self.outside
        return (
            f"published {sent} samples: {self.valid} valid, {self.no_eye} invalid (flagged, not "
            f"finite, or a confidence outside [0, 1]), {self.outside} outside the window; {self.rejected} rejected"
        )
