"""The anafi operator's Olympe process. The Rust operator starts it with
`.venv-olympe/bin/python anafi.py` and drives it over hitl_sdk::worker's pipes (hitl_worker.py,
written beside this file): `init` connects to the drone (or, with `connect: false`, only plays
`video_url`), each `tick` hands over the piloting percentages and a one-shot action and answers
with what the drone last said and the video frames decoded since (their Y planes after the reply,
as raw bytes). The safety logic, the velocity loop and every message are the operator's
(docs/devices/anafi.md); this file only talks to Olympe.

Usage: anafi.py"""

# First: it takes the real stdout for the protocol before Olympe's libraries write to it.
import hitl_worker

import collections
import math
import os
import sys
import threading
import time

# Frames decoded and not yet handed over: the newest are kept.
QUEUED_FRAMES = 4


def load():
    # Video decoding is long compute: off the operator's real-time priority, which the Rust
    # loop that decides what the drone does keeps.
    hitl_worker.leave_real_time()
    # Olympe registers its modules and pysdl2-dll warns about its binaries, on stderr, as they load.
    with hitl_worker.stderr_away():
        import olympe

    # Olympe logs every message it sends or receives at INFO: its warnings only.
    olympe.log.update_config(
        {"loggers": {"olympe": {"level": "WARNING"}, "ulog": {"level": "ERROR"}}}
    )
    return Anafi


class Anafi:
    def __init__(self, init: dict, line):
        import olympe

        self.olympe = olympe
        self.line = line
        self.lock = threading.Lock()
        self.frames = collections.deque()
        self.decoded = 0
        self.dropped = 0
        self.video_ended = False
        self.drone = None
        self.pdraw = None
        if init.get("connect", True):
            self.drone = olympe.Drone(init["ip"])
            # Olympe tries for about 45 s whatever `timeout` says; the operator's own deadline
            # ends this process sooner.
            if not self.drone.connect(retry=1):
                raise ConnectionError(f"no drone answered at {init['ip']}")
            self.apply(init["settings"])
            if not self.drone.start_piloting():
                raise ConnectionError("Olympe could not start its piloting interface")
            if init.get("video", True):
                self.drone.streaming.set_callbacks(raw_cb=self.frame, end_cb=self.ended)
                self.drone.streaming.start()
        elif init.get("video_url"):
            from olympe.features.video.pdraw import Pdraw

            self.pdraw = Pdraw()
            if not self.pdraw.play(
                url=init["video_url"], media_name="Front camera", raw_cb=self.frame, end_cb=self.ended
            ):
                raise ValueError(f"Pdraw cannot play {init['video_url']}")

    def apply(self, settings: dict) -> None:
        """What 100 % of a piloting percentage means: the velocity loop's assumptions."""
        from olympe.messages.ardrone3.PilotingSettings import MaxTilt
        from olympe.messages.ardrone3.SpeedSettings import MaxRotationSpeed, MaxVerticalSpeed

        for message, value in (
            (MaxTilt, settings["max_tilt_deg"]),
            (MaxVerticalSpeed, settings["max_vertical_speed_m_s"]),
            (MaxRotationSpeed, settings["max_rotation_speed_deg_s"]),
        ):
            if not self.drone(message(value)).wait(5).success():
                raise ConnectionError(f"the drone did not take {message.__name__} = {value}")

    def describe(self) -> dict:
        return {"olympe": getattr(self.olympe, "__version__", "?")}

    def frame(self, frame) -> None:
        """Pdraw's thread, per decoded frame (I420): the Y plane is copied, the frame not kept."""
        info = frame.info()["raw"]["frame"]["info"]
        width, height = int(info["width"]), int(info["height"])
        plane = frame.as_ndarray()[:height, :width].tobytes()
        with self.lock:
            self.frames.append((self.decoded, time.time_ns(), width, height, plane))
            self.decoded += 1
            while len(self.frames) > QUEUED_FRAMES:
                self.frames.popleft()
                self.dropped += 1

    def ended(self) -> None:
        with self.lock:
            self.video_ended = True

    def handle(self, request: dict):
        op = request["op"]
        if op != "tick":
            raise ValueError(f"unknown op {op!r}")
        if self.drone is not None:
            self.pilot(request)
        with self.lock:
            frames = list(self.frames)
            self.frames.clear()
            dropped, ended = self.dropped, self.video_ended
        meta = [
            {"number": n, "grab_ns": t, "width": w, "height": h} for (n, t, w, h, _) in frames
        ]
        payload = b"".join(f[4] for f in frames)
        answer = {
            "state": self.state() if self.drone is not None else None,
            "frames": meta,
            "dropped": dropped,
            "video_ended": ended,
            "bytes": len(payload),
        }
        return answer, payload

    def pilot(self, request: dict) -> None:
        from olympe.messages.ardrone3.Piloting import Landing, TakeOff

        roll, pitch, yaw, gaz = (int(x) for x in request["pcmd"])
        for x in (roll, pitch, yaw, gaz):
            if not -100 <= x <= 100:
                raise ValueError(f"a piloting percentage of {x}")
        # Olympe sends these at 40 Hz until `piloting_time` passes: if the operator stops
        # ticking, the drone stops being piloted by itself and hovers.
        self.drone.piloting(roll, pitch, yaw, gaz, float(request["piloting_time_s"]))
        action = request.get("action")
        if action == "takeoff":
            self.drone(TakeOff())
        elif action == "land":
            self.drone(Landing())
        elif action is not None:
            raise ValueError(f"unknown action {action!r}")

    def state(self) -> dict:
        from olympe.messages.ardrone3.PilotingState import (
            AltitudeChanged,
            AttitudeChanged,
            FlyingStateChanged,
            SpeedChanged,
        )
        from olympe.messages.common.CommonState import BatteryStateChanged

        def last(message):
            try:
                return self.drone.get_state(message)
            except Exception:  # not received yet
                return None

        def number(state, field):
            # A drone's NaN (a sensor not ready) is no JSON: said as "not known", never as a
            # reply that fails and would end the operator mid-flight.
            if state is None:
                return None
            value = float(state[field])
            return value if math.isfinite(value) else None

        speed = last(SpeedChanged)
        speed_ned = [number(speed, f) for f in ("speedX", "speedY", "speedZ")]
        flying = last(FlyingStateChanged)
        return {
            "connected": bool(self.drone.connected),
            "speed_ned_m_s": None if None in speed_ned else speed_ned,
            "yaw_rad": number(last(AttitudeChanged), "yaw"),
            "altitude_m": number(last(AltitudeChanged), "altitude"),
            "battery_percent": number(last(BatteryStateChanged), "percent"),
            "flying": None if flying is None else flying["state"].name,
        }

    def close(self) -> None:
        # Each step on its own: one that fails or times out (Pdraw's stop after the end of a
        # file does) must not keep the next from running, nor this process from ending.
        steps = []
        if self.pdraw is not None:
            # After the end of a file Pdraw is closing already, and its stop only times out.
            if not self.video_ended:
                steps.append(lambda: self.pdraw.stop(timeout=2))
            steps.append(self.pdraw.destroy)
        if self.drone is not None:
            steps += [self.drone.stop_piloting, self.drone.streaming.stop, self.drone.disconnect]
        for step in steps:
            try:
                step()
            except Exception as failure:
                self.line("WARN", f"while closing: {type(failure).__name__}: {failure}")


if __name__ == "__main__":
    code = hitl_worker.serve("olympe", load)
    sys.stderr.flush()
    # Olympe's own threads (its event loop, Pdraw's) are no daemons: after the engine has closed
    # they would keep the interpreter from ending.
    os._exit(code)
