"""The PyFlyt engine's processes driven in lockstep over their own protocol, as the sim drives
them (operators/sim/pyflyt/worker.py): each request steps whole control periods, so what is
checked here does not depend on this machine's speed. Run with .venv-pyflyt's python:

    pyflyt_check.py REPO

Exits 0 when every check holds, else prints what failed and exits 1."""

import json
import os
import math
import subprocess
import sys
from pathlib import Path

WORLD = {
    "arena": {"x_m": [-1.0, 40.0], "y_m": [-10.0, 10.0], "z_m": [0.0, 3.0]},
    "obstacles": [{"min_m": [30.0, -1.0, 0.0], "max_m": [31.0, 1.0, 2.0]}],
    "tag_wall": {"point_m": [40.0, 0.0, 1.2], "normal": [-1.0, 0.0, 0.0]},
}
STEPS_PER_S = 120  # PyFlyt's control rate (the engine reports step_s = 1/120)
failures = []


def check(ok: bool, what: str) -> None:
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)


class Engine:
    def __init__(self, worker: Path, role: str, init: dict):
        # The SDK's half of the protocol (hitl_worker.py), which the sim writes beside the scripts.
        sdk_python = worker.parents[3] / "sdk/python"
        env = {**os.environ, "PYTHONPATH": str(sdk_python)}
        self.process = subprocess.Popen(
            [sys.executable, str(worker), role], stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env
        )
        self.init = self.ask({"op": "init", **init})

    def ask(self, request: dict, raw: bool = False):
        self.process.stdin.write((json.dumps(request) + "\n").encode())
        self.process.stdin.flush()
        reply = json.loads(self.process.stdout.readline())
        if raw:
            return reply, self.process.stdout.read(reply.get("bytes", 0))
        return reply

    def fly(self, setpoint, seconds: float) -> dict:
        """`seconds` of one setpoint, in requests of at most a second (the engine's cap)."""
        steps, state = round(seconds * STEPS_PER_S), None
        while steps > 0:
            n = min(steps, STEPS_PER_S)
            state = self.ask({"op": "step", "n": n, "setpoint": setpoint, "armed": True})
            steps -= n
        return state

    def close(self) -> int:
        self.process.stdin.close()
        return self.process.wait(timeout=30)


def physics(worker: Path, seed: int = 5) -> Engine:
    return Engine(worker, "physics", {"world": WORLD, "seed": seed, "start": {"position_m": [0.0, 0.0, 1.2], "yaw_rad": 0.0}})


def flights(worker: Path) -> None:
    engine = physics(worker)
    check(abs(engine.init.get("step_s", 0) - 1 / STEPS_PER_S) < 1e-9, f"control period 1/120 s: {engine.init}")
    engine.fly([0, 0, 0, 0], 2.0)
    engine.fly([1.0, 0, 0, 0], 5.0)  # up to speed
    before = engine.fly([1.0, 0, 0, 0], 0.0 + 1 / STEPS_PER_S)
    after = engine.fly([1.0, 0, 0, 0], 2.0)
    travelled = after["position_m"][0] - before["position_m"][0]
    check(abs(travelled - 2.0) <= 0.1, f"u = 1 m/s for 2 s: {travelled:.3f} m along x (2 m ± 5 %)")
    check(abs(after["velocity_m_s"][0] - 1.0) < 0.05, f"... at {after['velocity_m_s'][0]:.3f} m/s")
    sideways = abs(after["position_m"][1] - before["position_m"][1])
    check(sideways < 0.05, f"... and {sideways:.3f} m sideways")
    check(abs(after["position_m"][2] - 1.2) < 0.15, f"... at height {after['position_m'][2]:.3f} m (held near 1.2 m)")

    engine.fly([0, 0, 0, 0], 3.0)
    start = engine.fly([0, 0, 0, 0], 1 / STEPS_PER_S)
    turned = engine.fly([0, 0, 0.5, 0], 2.0)
    dyaw = turned["yaw_rad"] - start["yaw_rad"]
    check(0.8 <= dyaw <= 1.05, f"yaw rate +0.5 rad/s for 2 s turns counter-clockwise: {dyaw:+.3f} rad")
    back = engine.fly([0, 0, -0.5, 0], 2.0)
    check(back["yaw_rad"] < turned["yaw_rad"] - 0.8, f"-0.5 rad/s turns back: {back['yaw_rad'] - turned['yaw_rad']:+.3f} rad")

    engine.fly([0, 0, 0, 0], 3.0)
    here = engine.fly([0, 0, 0, 0], 1 / STEPS_PER_S)
    yaw = here["yaw_rad"]
    left = engine.fly([0, 0.5, 0, 0], 3.0)
    dx, dy = (left["position_m"][i] - here["position_m"][i] for i in (0, 1))
    lateral = -math.sin(yaw) * dx + math.cos(yaw) * dy  # along the body's +y (left)
    check(lateral > 0.9, f"v = +0.5 m/s for 3 s moves left: {lateral:+.3f} m")
    up = engine.fly([0, 0, 0, 0.3], 2.0)
    check(up["position_m"][2] - left["position_m"][2] > 0.35, f"vz = +0.3 m/s for 2 s climbs: {up['position_m'][2] - left['position_m'][2]:+.3f} m")

    refused = engine.ask({"op": "step", "n": 1, "setpoint": [0, 0, float("nan"), 0], "armed": True})
    check("error" in refused, f"a NaN setpoint is refused: {refused}")
    alive = engine.ask({"op": "step", "n": 1, "setpoint": [0, 0, 0, 0], "armed": True})
    check("position_m" in alive, "... and the engine answers the next request")

    reset = engine.ask({"op": "reset", "position_m": [2.0, -1.0, 1.0], "yaw_rad": 1.0})
    check(
        max(abs(a - b) for a, b in zip(reset["position_m"], [2.0, -1.0, 1.0])) < 1e-6 and abs(reset["yaw_rad"] - 1.0) < 1e-6,
        f"a reset puts the vehicle at its new start: {reset['position_m']}, yaw {reset['yaw_rad']:.3f}",
    )
    # Disarmed, it falls as anything does: 0.2 s from 1 m is 0.196 m, and it keeps time.
    falling = engine.ask({"op": "step", "n": 24, "setpoint": [0, 0, 0, 0], "armed": False})
    fell = 1.0 - falling["position_m"][2]
    check(abs(fell - 0.196) < 0.03, f"disarmed, it falls: {fell:.3f} m in 0.2 s (g t²/2 = 0.196 m)")
    check(abs(falling["time_s"] - reset["time_s"] - 0.2) < 1e-6, f"... and 0.2 s passed: {falling['time_s'] - reset['time_s']:.4f} s")
    landed = engine.ask({"op": "step", "n": 120, "setpoint": [0, 0, 0, 0], "armed": False})
    check(landed["position_m"][2] < 0.1 and landed["contact"], f"... to the floor, touching it: z = {landed['position_m'][2]:.3f} m")

    # The e-stop's halt: horizontal motion and turning stop at once, the fall goes on.
    engine.ask({"op": "reset", "position_m": [2.0, 0.0, 1.5], "yaw_rad": 0.0})
    engine.fly([0, 0, 0, 0], 2.0)
    moving = engine.fly([1.5, 0.0, 0.5, -0.3], 2.0)
    halted = engine.ask({"op": "halt"})
    check(
        abs(moving["velocity_m_s"][0]) > 1.0 and abs(halted["velocity_m_s"][0]) < 1e-6 and abs(halted["velocity_m_s"][1]) < 1e-6 and abs(halted["yaw_rate_rad_s"]) < 1e-6,
        f"a halt stops it moving and turning: {moving['velocity_m_s'][0]:.2f} → {halted['velocity_m_s'][0]:.2f} m/s, yaw rate {halted['yaw_rate_rad_s']:.2f}",
    )
    check(abs(halted["velocity_m_s"][2] - moving["velocity_m_s"][2]) < 1e-6, "... its vertical speed stays, for the landing")
    check(engine.close() == 0, "closing its stdin ends the process cleanly")


def determinism(worker: Path) -> None:
    script = [([0, 0, 0, 0], 1.0), ([0.8, 0.3, 0.2, 0.1], 2.0), ([0, -0.5, -0.3, 0], 1.5)]
    runs = []
    for _ in range(2):
        engine = physics(worker, seed=11)
        runs.append([engine.fly(setpoint, seconds) for setpoint, seconds in script])
        engine.close()
    check(runs[0] == runs[1], "the same seed and requests give the same flight, to the bit")


def camera(worker: Path) -> None:
    cells = [[1] * 10] + [[1] + [0] * 8 + [1] for _ in range(8)] + [[1] * 10]
    h = 0.5 / 2 * 10 / 8  # the white border's half side for a 0.5 m black square
    tag = {
        # Facing -x from x = 6, as seen from the front: left is +y.
        "corners": [[6.0, h, 1.2 - h], [6.0, -h, 1.2 - h], [6.0, -h, 1.2 + h], [6.0, h, 1.2 + h]],
        "normal": [-1.0, 0.0, 0.0],
        "cells": cells,
    }
    # The tag floats at x = 5.5, a metre before the far wall: its own wall stands behind it.
    tag["corners"] = [[c[0] - 0.5, c[1], c[2]] for c in tag["corners"]]
    world = {
        "arena": {"x_m": [-1.0, 6.0], "y_m": [-3.0, 3.0], "z_m": [0.0, 3.0]},
        "obstacles": [],
        "tag_wall": {"point_m": [5.5, 0.0, 1.2], "normal": [-1.0, 0.0, 0.0]},
    }
    cam = {"width": 320, "height": 240, "fx": 250.0, "fy": 250.0, "cx": None, "cy": None, "pitch_down_deg": 0.0}
    for renderer in ("tiny", "egl"):
        draws_the_tag(worker, {"world": world, "tag": tag, "camera": cam, "renderer": renderer})


def draws_the_tag(worker: Path, init: dict) -> None:
    renderer = init["renderer"]
    engine = Engine(worker, "camera", init)
    # EGL falls back to tiny, with one line, where it cannot load; this machine has Mesa's.
    check(engine.init.get("renderer") == renderer, f"the {renderer} renderer: {engine.init}")
    reply, pixels = engine.ask({"op": "render", "position_m": [3.5, 0.0, 1.2], "yaw_rad": 0.0}, raw=True)
    check(len(pixels) == 320 * 240 == reply.get("bytes"), f"a 320x240 mono8 frame: {reply}")
    # 2 m from the tag: the black square spans 250 * 0.5 / 2 = 62.5 px around the centre.
    def mean(x0, x1, y0, y1):
        values = [pixels[y * 320 + x] for y in range(y0, y1) for x in range(x0, x1)]
        return sum(values) / len(values)

    black = mean(140, 180, 100, 140)  # inside the black square (all cells black here)
    white = mean(160 - 36, 160 + 36, 120 - 38, 120 - 35)  # the white border's top band
    wall = mean(10, 60, 10, 60)
    check(black < 0.5 * white, f"{renderer}: the tag is drawn where the pinhole puts it: black {black:.0f}, white border {white:.0f}")
    check(abs(wall - black) > 30, f"{renderer}: ... on a wall of another grey ({wall:.0f})")
    check(engine.close() == 0, f"{renderer}: the camera process ends cleanly")


def main() -> int:
    worker = Path(sys.argv[1]) / "operators/sim/pyflyt/worker.py"
    flights(worker)
    determinism(worker)
    camera(worker)
    print(f"{len(failures)} failed" if failures else "all checks hold")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
