"""The sim's PyFlyt engine, one role per process: `physics` (a PyFlyt QuadX in the world's boxes)
or `camera` (the world drawn by pybullet from the pose the sim hands it). The Rust sim starts
both with `.venv-pyflyt/bin/python worker.py ROLE` and drives them over hitl_sdk::worker's pipes
(hitl_worker.py, written beside this file; a camera frame follows its reply as raw bytes).
Everything else — commands, the watchdog, the e-stop, episodes, collisions, what is published —
stays in the sim (docs/devices/pyflyt.md), so this file only steps and draws.

Usage: worker.py physics|camera"""

# First: it takes the real stdout for the protocol before pybullet and PyFlyt print banners and
# cursor codes to it, from C and Python alike.
import hitl_worker

import sys


def load(role: str):
    with hitl_worker.stderr_away():
        if role == "physics":
            from physics import Physics

            return Physics
        from camera import Camera

        return Camera


def main(role: str) -> int:
    if role not in ("physics", "camera"):
        hitl_worker.line("ERROR", f"unknown role {role!r}: expected physics or camera")
        return 2
    if role == "camera":
        # The sim runs at real-time priority for its commands; drawing is long compute.
        hitl_worker.leave_real_time()
    return hitl_worker.serve("pyflyt", lambda: load(role))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else ""))
