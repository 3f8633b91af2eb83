"""Screen → image coordinates: gaze lands on the screen, the policy sees the first-person video
shown in a window of it. Image coordinates are normalised 0..1 with the origin top left, as the
`Gaze` message is."""

import math
from typing import Optional, Tuple

from params import Config


class Mapping:
    def __init__(self, config: Config):
        # Normalized screen coordinates are scaled to pixels first, so both units meet the window
        # in one frame.
        self.scale = (config.screen_w, config.screen_h) if config.units == "normalized" else (1.0, 1.0)
        self.window = config.window

    def to_image(self, x: float, y: float) -> Optional[Tuple[float, float]]:
        """The point in the video, or None when it is not finite or not inside the window."""
        px, py = x * self.scale[0], y * self.scale[1]
        w = self.window
        u, v = (px - w.x) / w.width, (py - w.y) / w.height
        if not (math.isfinite(u) and math.isfinite(v) and 0.0 <= u <= 1.0 and 0.0 <= v <= 1.0):
            return None
        return u, v
