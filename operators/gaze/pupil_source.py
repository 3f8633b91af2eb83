"""`pupil:HOST:PORT`: Pupil Core's gaze through Pupil Remote (ZeroMQ + msgpack). A REQ to
Pupil Remote asks for its SUB_PORT and its clock (`t`); a SUB socket then takes topic `gaze.3d.`,
whose `norm_pos` has its origin bottom left. Pupil not answering, or silent, is asked again with
backoff; nothing is published meanwhile."""

import math
import time
from typing import Callable, Iterator, Optional

from hitl_flow import Backoff, info, now_ns, warn
from report import State, missing
from sample import Item, Reject, Sample, implausible, number

TOPIC = b"gaze.3d."
ANSWER_TIMEOUT_MS = 1000
# Pupil sends gaze at the eye cameras' rate (120–200 Hz) while it runs: silence this long is a loss.
SILENT_S = 2.0
MAX_MESSAGE_BYTES = 1 << 20  # a gaze datum is a few kB; a peer's absurd frame is cut off by ZeroMQ


class PupilSource:
    def __init__(self, address: str):
        try:
            import msgpack
            import zmq
        except ImportError:
            raise missing("pyzmq==27.3.0 msgpack==1.2.4", "pupil:") from None
        self.zmq, self.msgpack = zmq, msgpack
        self.address = address
        self.context = zmq.Context.instance()

    def samples(self, running: Callable[[], bool]) -> Iterator[Item]:
        backoff, state = Backoff(), State()
        retrying = "retrying (backoff 0.25 → 5 s)"
        while running():
            answer = self._ask_remote()
            if answer is None:
                state.enter("not answering", warn, f"pupil: Pupil Remote at {self.address} not answering; {retrying}")
                backoff.wait(running)
                continue
            sub_port, offset_ns = answer
            sub = self._socket(self.zmq.SUB)
            sub.setsockopt(self.zmq.SUBSCRIBE, TOPIC)
            sub.connect(f"tcp://{self._host()}:{sub_port}")
            try:
                for item in self._receive(sub, offset_ns, running):
                    # Connected once gaze flows, not when Pupil Remote answers: Pupil without its
                    # eye process answers too, and must not flap between two lines.
                    if state.current != "connected":
                        backoff.reset()
                        state.enter(
                            "connected",
                            info,
                            f"pupil: receiving {TOPIC.decode()} from {self._host()}:{sub_port} "
                            f"(clock: ours = Pupil time + {offset_ns / 1e9:.6f} s)",
                        )
                    yield item
            finally:
                sub.close()
            if running():
                state.enter("no gaze", warn, f"pupil: no gaze from {self.address} for {SILENT_S:g} s; {retrying}")
                backoff.wait(running)

    def _host(self) -> str:
        return self.address.rpartition(":")[0]

    def _socket(self, kind):
        sock = self.context.socket(kind)
        sock.setsockopt(self.zmq.LINGER, 0)  # a peer that is gone must not hold up the close
        sock.setsockopt(self.zmq.RCVTIMEO, ANSWER_TIMEOUT_MS)
        sock.setsockopt(self.zmq.MAXMSGSIZE, MAX_MESSAGE_BYTES)
        return sock

    def _ask_remote(self) -> Optional[tuple]:
        """(SUB port, our clock minus Pupil's in ns), or None when Pupil Remote does not answer."""
        remote = self._socket(self.zmq.REQ)
        try:
            remote.connect(f"tcp://{self.address}")
            remote.send_string("SUB_PORT")
            port = remote.recv_string()
            before = now_ns()
            remote.send_string("t")
            pupil_s = number(remote.recv_string())
            after = now_ns()
        except (self.zmq.ZMQError, UnicodeDecodeError):  # zmq.Again: no answer in time
            return None
        finally:
            remote.close()
        if not port.isdigit() or not 0 < int(port) < 65536 or not math.isfinite(pupil_s * 1e9):
            return None
        return int(port), (before + after) // 2 - round(pupil_s * 1e9)

    def _receive(self, sub, offset_ns: int, running: Callable[[], bool]) -> Iterator[Item]:
        """Every message until shutdown or SILENT_S without one."""
        poller = self.zmq.Poller()
        poller.register(sub, self.zmq.POLLIN)
        last = time.monotonic()
        while running() and time.monotonic() - last < SILENT_S:
            if not poller.poll(100):
                continue
            last = time.monotonic()
            frames = sub.recv_multipart()
            yield self._sample(frames, offset_ns) if len(frames) >= 2 else Reject("a message without a payload")

    def _sample(self, frames: list, offset_ns: int) -> Item:
        try:
            datum = self.msgpack.unpackb(frames[1], raw=False)
        except Exception as error:  # noqa: BLE001 — any undecodable payload is counted, not raised
            return Reject(f"undecodable msgpack ({type(error).__name__})")
        if not isinstance(datum, dict):
            return Reject("the payload is not a map")
        pos, timestamp = datum.get("norm_pos"), number(datum.get("timestamp"))
        if not isinstance(pos, (list, tuple)) or len(pos) != 2:
            return Reject("norm_pos is not [x, y]")
        stamp = timestamp * 1e9
        if not math.isfinite(stamp):
            return Reject(f"timestamp {repr(datum.get('timestamp'))[:40]}")  # cut: a peer may send megabytes
        stamp_ns = round(stamp) + offset_ns
        # Pupil's norm_pos has its origin bottom left; the flow's, top left.
        x, y = number(pos[0]), 1.0 - number(pos[1])
        return implausible(stamp_ns, now_ns()) or Sample(stamp_ns, x, y, True, number(datum.get("confidence")))
