"""The anafi operator's Olympe process on its own, with the real Olympe of .venv-olympe and no
drone: Olympe and every message the process uses import; Pdraw, Olympe's video pipeline (the one
that decodes the drone's RTSP stream), replays a test-made H.264 MP4 whose track is named "Front
camera", as the Anafi's own recordings are, and the process hands over each frame's Y plane, in
order, through hitl_sdk::worker's protocol.

Usage: .venv-olympe/bin/python tests/python/anafi_check.py REPO"""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import av
import numpy as np

FRAMES = 60
failures = []


def check(ok: bool, what: str) -> None:
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)


def draw(number: int, width: int = 640, height: int = 480) -> np.ndarray:
    """16 white-or-black blocks along the top, most significant bit first (as the camera tests)."""
    img = np.zeros((height, width), np.uint8)
    for bit in range(16):
        if (number >> (15 - bit)) & 1:
            img[10:30, 20 + 40 * bit : 40 + 40 * bit] = 255
    return img


def read_number(plane: np.ndarray) -> int:
    number = 0
    for bit in range(16):
        number = (number << 1) | int(plane[20, 30 + 40 * bit] > 127)
    return number


def make_mp4(path: Path) -> None:
    out = av.open(str(path), "w")
    out.metadata["title"] = "Front camera"
    stream = out.add_stream("libx264", rate=30)
    stream.width, stream.height, stream.pix_fmt = 640, 480, "yuv420p"
    # zerolatency: no frame held back in the encoder or decoder, as the drone streams (without it
    # Pdraw never hands over the last frame of the file).
    stream.options = {"profile": "baseline", "tune": "zerolatency", "g": "30"}
    stream.metadata["handler_name"] = "Front camera"
    # One more than is checked: Pdraw never hands over a file's last frame (its decoder holds
    # one back, which a live stream never notices).
    for n in range(FRAMES + 1):
        frame = av.VideoFrame.from_ndarray(np.stack([draw(n)] * 3, -1), format="rgb24")
        for packet in stream.encode(frame):
            out.mux(packet)
    for packet in stream.encode():
        out.mux(packet)
    out.close()


class Process:
    def __init__(self, scripts: Path):
        self.p = subprocess.Popen(
            [sys.executable, "-E", "-s", str(scripts / "anafi.py")],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
        )

    def ask(self, request: dict):
        self.p.stdin.write((json.dumps(request) + "\n").encode())
        self.p.stdin.flush()
        reply = json.loads(self.p.stdout.readline())
        return reply, self.p.stdout.read(reply.get("bytes", 0))

    def close(self) -> int:
        self.p.stdin.close()
        return self.p.wait(timeout=30)


def imports() -> None:
    from olympe.messages.ardrone3.Piloting import Landing, TakeOff  # noqa: F401
    from olympe.messages.ardrone3.PilotingSettings import MaxTilt  # noqa: F401
    from olympe.messages.ardrone3.PilotingState import (  # noqa: F401
        AltitudeChanged,
        AttitudeChanged,
        FlyingStateChanged,
        SpeedChanged,
    )
    from olympe.messages.ardrone3.SpeedSettings import MaxRotationSpeed, MaxVerticalSpeed  # noqa: F401
    from olympe.messages.common.CommonState import BatteryStateChanged  # noqa: F401
    from olympe.features.video.pdraw import Pdraw  # noqa: F401

    check(True, "Olympe and every message the process sends or reads import")


def replay(repo: Path) -> None:
    with tempfile.TemporaryDirectory(prefix="anafi-check-") as tmp:
        tmp = Path(tmp)
        video = tmp / "front.mp4"
        make_mp4(video)
        # The scripts as the operator writes them: its own and the SDK's half of the protocol.
        for source in (repo / "operators/anafi/olympe/anafi.py", repo / "sdk/python/hitl_worker.py"):
            (tmp / source.name).write_text(source.read_text())
        process = Process(tmp)
        reply, _ = process.ask({"op": "init", "connect": False, "video_url": f"file://{video}"})
        check(reply.get("ok") is True, f"Pdraw opens the MP4: {reply}")
        numbers, sizes, stamps, dropped = [], set(), [], 0
        # Pdraw plays in real time (2 s); its decoder hands over the last frame after it has
        # said the file ended, so the frames are waited for, not the end.
        deadline = time.monotonic() + 60
        ended = False
        while len(numbers) < FRAMES and time.monotonic() < deadline:
            reply, payload = process.ask({"op": "tick"})
            at = 0
            for frame in reply["frames"]:
                w, h = frame["width"], frame["height"]
                plane = np.frombuffer(payload[at : at + w * h], np.uint8).reshape(h, w)
                at += w * h
                numbers.append(read_number(plane))
                sizes.add((w, h))
                stamps.append(frame["grab_ns"])
            if at != len(payload):
                check(False, f"the bytes are the frames announced: {at} of {len(payload)}")
            dropped = reply["dropped"]
            ended = reply["video_ended"]
            time.sleep(0.01)
        check(numbers == list(range(FRAMES)), f"every frame, in order: {numbers}")
        check(sizes == {(640, 480)}, f"the Y plane at the video's size: {sizes}")
        check(dropped == 0, f"none dropped: {dropped}")
        check(stamps == sorted(stamps), "grab stamps in order")
        for _ in range(100):
            if ended:
                break
            ended = process.ask({"op": "tick"})[0]["video_ended"]
            time.sleep(0.01)
        check(ended, "the end of the file is said")
        reply, _ = process.ask({"op": "fly"})
        check("error" in reply, f"an unknown request is an answer, not a crash: {reply}")
        check(process.close() == 0, "the process ends with its input")


def main() -> int:
    repo = Path(sys.argv[1])
    imports()
    replay(repo)
    print(f"{len(failures)} failed" if failures else "all checks hold")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
