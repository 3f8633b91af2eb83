"""The small Python SDK for hitl-flow operators.

An operator started by ``hitl-flow up`` (``run: [python3, my_op.py]``) finds its wiring in the
``HITL_NODE`` environment variable. Messages are CBOR maps (``cbor2``) with a ``header`` of
``seq`` and ``stamp_ns``, exactly as the Rust operators send them::

    from hitl_flow import Node

    with Node.from_env() as node:
        ticks = node.input("tick")
        out = node.output("tick")
        while node.running:
            tick = ticks.recv(timeout=0.1)
            if tick is not None:
                out.send({"count": tick["count"], "payload": b""})
"""

from __future__ import annotations

import json
import os
import queue
import signal
import sys
import time
from typing import Any, Optional

import cbor2
import zenoh

__all__ = ["Node", "Input", "Output", "WiringError", "now_ns", "log"]

ENV_VAR = "HITL_NODE"


class WiringError(RuntimeError):
    """The environment does not hold a usable wiring, or a port is not wired."""


def now_ns() -> int:
    """Wall-clock nanoseconds since the Unix epoch: the unit of every ``stamp_ns``."""
    return time.time_ns()


def log(node: str, message: str) -> None:
    """One line on stderr; the launcher prefixes it with the operator's name."""
    print(f" INFO {message}", file=sys.stderr, flush=True)


class Input:
    """A subscription. ``mode`` ``every`` queues every message; ``latest`` keeps the newest."""

    def __init__(self, session: zenoh.Session, name: str, wiring: dict):
        self.name = name
        self.type = wiring.get("type")
        self.latest = wiring.get("mode") == "latest"
        self.decode_errors = 0
        self._queue: queue.Queue = queue.Queue(maxsize=1 if self.latest else max(1, wiring.get("queue", 1024)))
        self._subscriber = session.declare_subscriber(wiring["key"], self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        if self.latest:
            try:
                self._queue.get_nowait()
            except queue.Empty:
                pass
            self._queue.put_nowait(payload)
        else:
            self._queue.put(payload)  # blocks when full: backpressure, never a silent drop

    def recv(self, timeout: Optional[float] = None) -> Optional[dict]:
        """The next message as a dict, or ``None`` after ``timeout`` seconds."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                payload = self._queue.get(timeout=left)
            except queue.Empty:
                return None
            try:
                return cbor2.loads(payload)
            except Exception as error:  # noqa: BLE001 — any decode failure is counted, not raised
                self.decode_errors += 1
                print(f" WARN input '{self.name}': dropped undecodable message: {error}", file=sys.stderr, flush=True)
                if deadline is not None and time.monotonic() >= deadline:
                    return None


class Output:
    """A publisher. ``send`` numbers messages (``header.seq`` from 0) and stamps them."""

    def __init__(self, session: zenoh.Session, name: str, wiring: dict):
        self.name = name
        self.type = wiring.get("type")
        encoding = zenoh.Encoding.APPLICATION_CBOR
        if self.type:
            encoding = encoding.with_schema(self.type)
        self._publisher = session.declare_publisher(
            wiring["key"], encoding=encoding, congestion_control=zenoh.CongestionControl.BLOCK
        )
        self.next_seq = 0

    def send(self, message: dict, stamp_ns: Optional[int] = None) -> int:
        """Publishes ``message`` (a dict of the output's type, without header); returns its seq."""
        seq = self.next_seq
        body = dict(message)
        body["header"] = {"seq": seq, "stamp_ns": stamp_ns or now_ns()}
        self._publisher.put(cbor2.dumps(body))
        self.next_seq += 1
        return seq

    def wait_for_subscribers(self, timeout: float) -> bool:
        """Waits until a subscriber matches, at most ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not self._publisher.matching_status.matching:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.005)
        return True


class Node:
    """One operator's membership of a flow: session, wiring, liveliness token, shutdown flag."""

    def __init__(self, wiring: dict):
        self.wiring = wiring
        self.name: str = wiring["operator"]
        self.flow: str = wiring["flow"]
        self.params: dict = wiring.get("params") or {}
        self.running = True
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        zenoh_config = wiring["zenoh"]
        text = zenoh_config if isinstance(zenoh_config, str) else json.dumps(zenoh_config)
        self.session = zenoh.open(zenoh.Config.from_json5(text))
        self._token = self.session.liveliness().declare_token(f"hitl/{self.flow}/@alive/{self.name}")

    @classmethod
    def from_env(cls) -> "Node":
        text = os.environ.get(ENV_VAR)
        if text is None:
            raise WiringError(f"{ENV_VAR} is not set: operators are started by `hitl-flow up FILE`")
        return cls(json.loads(text))

    def _on_signal(self, _signum: int, _frame: Any) -> None:
        self.running = False

    def input(self, name: str) -> Input:
        inputs = self.wiring.get("inputs", {})
        if name not in inputs:
            raise WiringError(f"operator '{self.name}' has no input '{name}' wired (wired: {', '.join(inputs) or 'none'})")
        return Input(self.session, name, inputs[name])

    def output(self, name: str) -> Output:
        outputs = self.wiring.get("outputs", {})
        if name not in outputs:
            raise WiringError(
                f"operator '{self.name}' has no output '{name}' (declared: {', '.join(outputs) or 'none'}); "
                "declare it under `outputs:` in the dataflow"
            )
        return Output(self.session, name, outputs[name])

    def close(self) -> None:
        self._token.undeclare()
        self.session.close()

    def __enter__(self) -> "Node":
        return self

    def __exit__(self, *_exc: Any) -> None:
        self.close()
