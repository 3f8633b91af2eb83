"""A test eye tracker: an LSL outlet (type `Gaze`) pushing a seeded synthetic trace in real time at
120 Hz, with known events — fixations of 200–600 ms (0.1° noise), saccades (a cosine move at a
mean 300–500 °/s, its peak π/2 times that) and blinks (NaN for 100–300 ms) — and the truth beside
it, one CSV row per pushed sample: `index,t,x,y,valid,label` (t: the sample's LSL time stamp, s;
x, y: normalised screen coordinates, origin top left; label: fixation, saccade or invalid).

    lsl_gaze_outlet.py --name NAME --duration S --truth PATH [--channels 2|3] [--seed N]
                       [--absurd] [--consumer-wait S]

It keeps LSL on this machine (configs/lsl/loopback.cfg through LSLAPICFG, unless that is set),
waits for a consumer before the first sample, and exits 0 after the last (1 if none came).
`--absurd` also pushes a few samples at ±inf and 1e30, which a consumer must take as invalid.
"""

import argparse
import csv
import math
import os
import random
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
os.environ.setdefault("LSLAPICFG", os.path.join(HERE, "..", "..", "configs", "lsl", "loopback.cfg"))
import pylsl  # noqa: E402 — after LSLAPICFG, which liblsl reads at its first use

RATE_HZ = 120.0
# The thesis's display: 23.8" diagonal, 16:9, 1920 × 1080, the eye 61 cm from its centre.
WIDTH_PX, HEIGHT_PX = 1920, 1080
DIAGONAL_CM = 23.8 * 2.54
WIDTH_CM = DIAGONAL_CM * 16 / math.hypot(16, 9)
PX_CM = WIDTH_CM / WIDTH_PX  # square pixels
EYE_CM = 61.0


def to_cm(x: float, y: float) -> tuple:
    """A normalised screen point, in cm from the screen's centre."""
    return ((x - 0.5) * WIDTH_PX * PX_CM, (y - 0.5) * HEIGHT_PX * PX_CM)


def angle_deg(a: tuple, b: tuple) -> float:
    """The visual angle between two normalised screen points, seen from the eye."""
    (ax, ay), (bx, by) = to_cm(*a), to_cm(*b)
    dot = ax * bx + ay * by + EYE_CM * EYE_CM
    norms = math.sqrt(ax * ax + ay * ay + EYE_CM * EYE_CM) * math.sqrt(bx * bx + by * by + EYE_CM * EYE_CM)
    return math.degrees(math.acos(min(1.0, dot / norms)))


def deg_to_norm(deg: float) -> tuple:
    """How far `deg` reaches at the screen's centre, as normalised (x, y) extents."""
    cm = EYE_CM * math.tan(math.radians(deg))
    return cm / (WIDTH_PX * PX_CM), cm / (HEIGHT_PX * PX_CM)


def trace(rng: random.Random, count: int, absurd: bool):
    """`count` samples as (x, y, valid, label): fixations, saccades between them, and blinks."""
    noise_x, noise_y = deg_to_norm(0.1)
    here = (0.5, 0.5)
    out = []
    while len(out) < count:
        for _ in range(int(rng.uniform(0.2, 0.6) * RATE_HZ)):  # a fixation of 200–600 ms
            out.append((here[0] + rng.gauss(0, noise_x), here[1] + rng.gauss(0, noise_y), True, "fixation"))
        if rng.random() < 0.2:  # a blink: the tracker loses the eye for 100–300 ms
            out.extend([(math.nan, math.nan, False, "invalid")] * int(rng.uniform(0.1, 0.3) * RATE_HZ))
        if absurd and rng.random() < 0.2:
            out.extend([(math.inf, 0.5, False, "invalid"), (1e30, -1e30, False, "invalid"), (0.5, -math.inf, False, "invalid")])
        there = (rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.9))
        speed = rng.uniform(300, 500)  # mean angular speed, °/s
        steps = max(1, round(angle_deg(here, there) / speed * RATE_HZ))
        for i in range(1, steps + 1):  # a smooth (cosine) move: slow, fast, slow
            f = (1 - math.cos(math.pi * i / steps)) / 2
            out.append((here[0] + f * (there[0] - here[0]), here[1] + f * (there[1] - here[1]), True, "saccade"))
        here = there
    return out[:count]


def main() -> int:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--name", required=True)
    args.add_argument("--duration", type=float, required=True, help="seconds of samples")
    args.add_argument("--truth", required=True, help="CSV of every pushed sample")
    args.add_argument("--channels", type=int, choices=(2, 3), default=2, help="x, y [, confidence]")
    args.add_argument("--seed", type=int, default=1)
    args.add_argument("--absurd", action="store_true", help="also push ±inf and 1e30 samples")
    args.add_argument("--consumer-wait", type=float, default=30.0, help="seconds to wait for a consumer")
    a = args.parse_args()
    samples = trace(random.Random(a.seed), int(a.duration * RATE_HZ), a.absurd)
    info = pylsl.StreamInfo(a.name, "Gaze", a.channels, RATE_HZ, pylsl.cf_float32, f"{a.name}-fixture")
    outlet = pylsl.StreamOutlet(info)
    if not outlet.wait_for_consumers(a.consumer_wait):
        print(f"lsl_gaze_outlet: no consumer of '{a.name}' within {a.consumer_wait:g} s", file=sys.stderr)
        return 1
    # One line when the first consumer is there, so a benchmark can time the push alone.
    print(f"lsl_gaze_outlet: a consumer of '{a.name}' connected; pushing", file=sys.stderr, flush=True)
    start = pylsl.local_clock()
    with open(a.truth, "w", newline="") as f:
        truth = csv.writer(f, lineterminator="\n")
        truth.writerow(["index", "t", "x", "y", "valid", "label"])
        for index, (x, y, valid, label) in enumerate(samples):
            t = start + index / RATE_HZ  # stamped as a device would, at acquisition
            time.sleep(max(0.0, t - pylsl.local_clock()))
            values = [x, y, 0.95 if valid else 0.0][: a.channels]
            outlet.push_sample(values, t)
            truth.writerow([index, f"{t:.6f}", x, y, int(valid), label])
    time.sleep(0.5)  # the last chunk reaches the consumer before the outlet closes
    print(f"lsl_gaze_outlet: pushed {len(samples)} samples of '{a.name}'", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
