"""A test Pupil Core: Pupil Remote on 127.0.0.1 (REQ/REP: `SUB_PORT`, `t`) and a publisher of
`gaze.3d.01.` datums (msgpack: `topic`, `norm_pos` with its origin bottom left, `confidence`,
`timestamp` in Pupil time), as Pupil Capture speaks them, at 120 Hz in real time.

    pupil_mock.py --port PORT --duration S --truth PATH [--seed N] [--absurd] [--subscriber-wait S]

It starts publishing once a subscriber to `gaze.3d.` is there, keeps answering Pupil Remote
meanwhile, and writes one CSV row per datum sent: `index,t,x,y,valid,label` (t: its Pupil
timestamp; x, y: normalised, origin top left; label: fixation, saccade, invalid — sent, but not a
finite point — or rejected: a datum a consumer cannot take, sent only with `--absurd`).
"""

import argparse
import csv
import math
import random
import sys
import time

import msgpack
import zmq

RATE_HZ = 120.0
# Pupil time has an epoch of its own; this one is far from ours so that a consumer must convert.
PUPIL_EPOCH_S = -1000.0


def pupil_time() -> float:
    return time.monotonic() + PUPIL_EPOCH_S


def trace(rng: random.Random, count: int, absurd: bool):
    """(x, y top-left, confidence, label, payload override or None) per datum."""
    out, here = [], (0.5, 0.5)
    while len(out) < count:
        for _ in range(int(rng.uniform(0.2, 0.6) * RATE_HZ)):
            out.append((here[0] + rng.gauss(0, 0.002), here[1] + rng.gauss(0, 0.002), rng.uniform(0.8, 1.0), "fixation", None))
        if absurd and rng.random() < 0.3:
            out.append((math.nan, 0.5, 1.0, "invalid", None))
            out.append((0, 0, 0, "rejected", b"\xc1 not msgpack"))
            out.append((0, 0, 0, "rejected", msgpack.packb({"norm_pos": "middle", "timestamp": 0})))
            out.append((0, 0, 0, "rejected", msgpack.packb([1, 2, 3])))
        there = (rng.uniform(0.1, 0.9), rng.uniform(0.1, 0.9))
        for i in range(1, 4):  # a saccade over 3 samples (25 ms)
            f = i / 3
            out.append((here[0] + f * (there[0] - here[0]), here[1] + f * (there[1] - here[1]), 0.9, "saccade", None))
        here = there
    return out[:count]


def main() -> int:
    args = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    args.add_argument("--port", type=int, required=True, help="Pupil Remote's port (Pupil's default: 50020)")
    args.add_argument("--duration", type=float, required=True)
    args.add_argument("--truth", required=True)
    args.add_argument("--seed", type=int, default=1)
    args.add_argument("--absurd", action="store_true", help="also send NaN and undecodable datums")
    args.add_argument("--subscriber-wait", type=float, default=30.0)
    a = args.parse_args()
    datums = trace(random.Random(a.seed), int(a.duration * RATE_HZ), a.absurd)
    context = zmq.Context()
    remote = context.socket(zmq.REP)
    remote.bind(f"tcp://127.0.0.1:{a.port}")
    pub = context.socket(zmq.XPUB)  # XPUB: it hears subscriptions, so it can wait for one
    pub_port = pub.bind_to_random_port("tcp://127.0.0.1")
    poller = zmq.Poller()
    poller.register(remote, zmq.POLLIN)
    poller.register(pub, zmq.POLLIN)

    def serve(until: float, for_subscriber: bool = False) -> bool:
        """Answers Pupil Remote until `until` (monotonic), or `for_subscriber` until a gaze
        subscription comes; whether one came."""
        while True:
            left = until - time.monotonic()
            if left <= 0:
                return False
            ready = dict(poller.poll(max(1, int(left * 1000))))
            if remote in ready:
                request = remote.recv_string()
                remote.send_string({"SUB_PORT": str(pub_port), "t": repr(pupil_time())}.get(request, "Unknown command."))
            if pub in ready and pub.recv().startswith(b"\x01gaze") and for_subscriber:
                return True

    if not serve(time.monotonic() + a.subscriber_wait, for_subscriber=True):
        print(f"pupil_mock: no subscriber to gaze.3d. within {a.subscriber_wait:g} s", file=sys.stderr)
        return 1
    start = time.monotonic()
    with open(a.truth, "w", newline="") as f:
        truth = csv.writer(f, lineterminator="\n")
        truth.writerow(["index", "t", "x", "y", "valid", "label"])
        for index, (x, y, confidence, label, payload) in enumerate(datums):
            serve(start + index / RATE_HZ)
            t = pupil_time()
            if payload is None:
                datum = {"topic": "gaze.3d.01.", "norm_pos": [x, 1.0 - y], "confidence": confidence, "timestamp": t}
                payload = msgpack.packb(datum)
            pub.send_multipart([b"gaze.3d.01.", payload])
            truth.writerow([index, f"{t:.6f}", x, y, int(label in ("fixation", "saccade")), label])
    serve(time.monotonic() + 0.5)  # the last datums reach the subscriber before the sockets close
    print(f"pupil_mock: sent {len(datums)} datums", file=sys.stderr)
    context.destroy(linger=0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
