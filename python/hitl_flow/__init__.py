"""The small Python SDK for hitl-flow operators.

An operator started by ``hitl-flow up`` (``run: [python3, my_op.py]``) finds its wiring in the
``HITL_NODE`` environment variable. Messages are CBOR maps (``cbor2``) with a ``header`` of
``seq``, ``stamp_ns`` and ``stream`` (the output's random id), exactly as the Rust operators
send them::

    from hitl_flow import Node

    with Node.from_env() as node:
        ticks = node.input("tick")
        out = node.output("tick")
        while node.running:
            tick = ticks.recv(timeout=0.1)
            if tick is not None:
                out.send({"count": tick["count"], "payload": b""})

An operator with several sources waits on all of them at once with :meth:`Node.events`: inputs,
timers and control requests, woken by the first arrival, served in a declared priority::

    with Node.from_env() as node:
        node.input("human")                 # declared first: served first
        node.input("image")
        node.control("estop")
        for event in node.events(timers={"tick": 0.02}):
            if event.kind == "control":
                event.reply({"ok": True, "operator": node.name})
"""

from __future__ import annotations

import collections
import json
import math
import os
import secrets
import signal
import sys
import threading
import time
from typing import Any, Callable, Dict, Iterator, List, Optional

import cbor2
import zenoh

__all__ = ["Node", "Input", "Output", "Control", "Event", "WiringError", "DEFAULT_CONSUMER_WAIT_S", "first_non_finite", "now_ns", "log"]

ENV_VAR = "HITL_NODE"

# How long a source's start barrier (:meth:`Output.wait_for_subscribers`) waits for a first
# consumer when the operator does not say: the Rust SDK's ``DEFAULT_CONSUMER_WAIT``.
DEFAULT_CONSUMER_WAIT_S = 10.0


class WiringError(RuntimeError):
    """The environment does not hold a usable wiring, or a port is not wired."""


def now_ns() -> int:
    """Wall-clock nanoseconds since the Unix epoch: the unit of every ``stamp_ns``."""
    return time.time_ns()


def log(node: str, message: str) -> None:
    """One line on stderr; the launcher prefixes it with the operator's name."""
    info(message)


def _line(level: str, message: str) -> None:
    # The Rust operators' format (` INFO …`, ` WARN …`, `ERROR …`): the launcher colours and
    # prefixes it the same way, and `hitl-flow logs` filters it alike.
    print(f"{level:>5} {message}", file=sys.stderr, flush=True)


def info(message: str) -> None:
    """An ``INFO`` line on stderr (the launcher prefixes the operator's name)."""
    _line("INFO", message)


def warn(message: str) -> None:
    """A ``WARN`` line: something went wrong, and the operator goes on."""
    _line("WARN", message)


def error(message: str) -> None:
    """An ``ERROR`` line: what failed and what to do; the operator usually exits after it."""
    _line("ERROR", message)


def wiring_from_env() -> dict:
    """The wiring ``hitl-flow up`` gave this operator (its params under ``"params"``), without
    opening a session."""
    text = os.environ.get(ENV_VAR)
    if text is None:
        raise WiringError(f"{ENV_VAR} is not set: operators are started by `hitl-flow up FILE`")
    return json.loads(text)


def checking() -> bool:
    """Whether this run is the operator's own check of its params (``check: true`` in the flow:
    ``hitl-flow check`` and ``up`` run the program once with ``--check``). Then it checks
    ``wiring_from_env()["params"]`` — and the files they name — prints ``error(...)`` lines and
    exits non-zero if any is wrong, exits 0 if not; it opens no session and starts nothing."""
    return "--check" in sys.argv[1:]


class Backoff:
    """Retry waits for a source that is not answering: 0.25 s, doubling up to 5 s, back to 0.25
    once it answers (as the Rust operators' links). ``wait`` sleeps in 50 ms slices and returns
    early once ``running()`` is false, so a shutdown is obeyed at once."""

    FIRST_S, MAX_S = 0.25, 5.0

    def __init__(self) -> None:
        self.next_s = self.FIRST_S

    def reset(self) -> None:
        self.next_s = self.FIRST_S

    def wait(self, running: Callable[[], bool]) -> None:
        sleep_while(self.next_s, running)
        self.next_s = min(self.next_s * 2, self.MAX_S)


def sleep_while(seconds: float, running: Callable[[], bool]) -> None:
    """Sleeps ``seconds``, in short slices, while ``running()`` holds."""
    deadline = time.monotonic() + seconds
    while running():
        left = deadline - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, 0.05))


#: The message types that carry provenance (a ``chain``), as the Rust schemas mark them
#: (``message!(chained ...)``); an output of one of them adds its operator's hop.
CHAINED_TYPES = frozenset({"Image", "Features", "PolicyAction", "HumanInput", "VehicleCommand"})
#: As ``Chain::MAX_HOPS`` and ``Chain::MAX_OPERATOR_BYTES``: a chain never grows without bound.
MAX_HOPS = 16
MAX_OPERATOR_BYTES = 64


def chain_of(message: dict) -> dict:
    """The provenance of a received message: its chain, or one that starts at its stamp when its
    type carries none (as the Rust SDK's ``Cause::of``)."""
    chain = message.get("chain")
    if isinstance(chain, dict) and isinstance(chain.get("hops"), list):
        return chain
    header = message.get("header") or {}
    return {"origin_ns": int(header.get("stamp_ns", 0)), "hops": []}


def extended(chain: dict, hop: dict) -> dict:
    """``chain`` continued by ``hop``, within :data:`MAX_HOPS` (the origin's hop is kept, the
    oldest after it dropped) and with operator names cut to :data:`MAX_OPERATOR_BYTES`."""
    hops = [dict(h) for h in chain.get("hops") or [] if isinstance(h, dict)]
    keep = MAX_HOPS - 1
    if len(hops) > keep:
        del hops[1 : 1 + len(hops) - keep]
    hops.append(dict(hop))
    for h in hops:
        name = str(h.get("operator", "")).encode()
        if len(name) > MAX_OPERATOR_BYTES:
            h["operator"] = name[:MAX_OPERATOR_BYTES].decode(errors="ignore")
    return {"origin_ns": int(chain.get("origin_ns", 0)), "hops": hops}


def first_non_finite(value: Any, path: str = "") -> Optional[str]:
    """The path of the first NaN or infinity in a message (``"action[2]"``), or ``None``."""
    if isinstance(value, float):
        return None if math.isfinite(value) else (path or "(the value itself)")
    if isinstance(value, dict):
        for key, item in value.items():
            found = first_non_finite(item, f"{path}.{key}" if path else str(key))
            if found is not None:
                return found
    elif isinstance(value, (list, tuple)):
        for index, item in enumerate(value):
            found = first_non_finite(item, f"{path}[{index}]")
            if found is not None:
                return found
    return None


class _Hub:
    """Where Zenoh's callbacks leave arrivals for the operator: one condition for the whole node,
    so one wait can be woken by any input, control request, timer deadline or shutdown."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.stopped = False

    def stop(self) -> None:
        with self.cond:
            self.stopped = True
            self.cond.notify_all()


class Input:
    """A subscription. ``mode`` ``every`` queues every message; ``latest`` keeps the newest.

    Read it alone with :meth:`recv`, or together with every other source through
    :meth:`Node.events`.
    """

    def __init__(
        self, session: zenoh.Session, name: str, wiring: dict, hub: Optional[_Hub] = None, operator: str = ""
    ):
        self.name = name
        self.operator = operator
        self.type = wiring.get("type")
        self.latest = wiring.get("mode") == "latest"
        self.capacity = 1 if self.latest else max(1, int(wiring.get("queue", 1024)))
        self.decode_errors = 0
        self._hub = hub or _Hub()
        self._pending: collections.deque = collections.deque()  # (payload bytes, received_ns)
        self._subscriber = session.declare_subscriber(wiring["key"], self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        arrival = (sample.payload.to_bytes(), time.time_ns())
        hub = self._hub
        with hub.cond:
            if self.latest:
                self._pending.clear()
            else:
                # A full queue blocks Zenoh's thread: backpressure, never a silent drop.
                while len(self._pending) >= self.capacity and not hub.stopped:
                    hub.cond.wait()
                if hub.stopped:
                    return
            self._pending.append(arrival)
            hub.cond.notify_all()

    def _take(self) -> Optional[tuple]:
        """The oldest pending arrival, if any; call with the hub's lock held."""
        if not self._pending:
            return None
        arrival = self._pending.popleft()
        if not self.latest:
            self._hub.cond.notify_all()  # room again for a blocked sender
        return arrival

    def _decode(self, payload: bytes) -> Optional[dict]:
        try:
            return cbor2.loads(payload)
        except Exception as error:  # noqa: BLE001 — any decode failure is counted, not raised
            self.decode_errors += 1
            print(f" WARN input '{self.name}': dropped undecodable message: {error}", file=sys.stderr, flush=True)
            return None

    def recv(self, timeout: Optional[float] = None) -> Optional[dict]:
        """The next message as a dict, or ``None`` after ``timeout`` seconds or at shutdown."""
        deadline = None if timeout is None else time.monotonic() + timeout
        cond = self._hub.cond
        while True:
            with cond:
                while True:
                    arrival = self._take()
                    if arrival is not None:
                        break
                    if self._hub.stopped:
                        return None
                    left = None if deadline is None else deadline - time.monotonic()
                    if left is not None and left <= 0:
                        return None
                    cond.wait(left)
            message = self._decode(arrival[0])
            if message is not None:
                return message


class Control:
    """A control verb the operator answers: a queryable on ``hitl/<flow>/@ctl/<operator>/<verb>``.

    Requests arrive as ``"control"`` events of :meth:`Node.events`; answer each with
    :meth:`Event.reply`.
    """

    def __init__(self, session: zenoh.Session, key: str, verb: str, hub: _Hub):
        self.verb = verb
        self.key = key
        self._hub = hub
        self._pending: collections.deque = collections.deque()  # (query, received_ns)
        self._queryable = session.declare_queryable(key, self._on_query)

    def _on_query(self, query: zenoh.Query) -> None:
        with self._hub.cond:
            self._pending.append((query, time.time_ns()))
            self._hub.cond.notify_all()

    def _take(self) -> Optional[tuple]:
        return self._pending.popleft() if self._pending else None


class Event:
    """One thing that happened, as :meth:`Node.events` yields it.

    ``kind``: ``"input"``, ``"timer"`` or ``"control"``; ``name``: the input's name, the timer's
    name or the control verb; ``value``: the decoded message (a dict) for an input, ``None`` for
    a timer, the request's payload bytes for a control request; ``received_ns``: wall-clock ns
    (``time.time_ns()``) when it arrived, comparable with a message's ``header.stamp_ns``.
    """

    __slots__ = ("kind", "name", "value", "received_ns", "_query", "_key")

    def __init__(self, kind: str, name: str, value: Any, received_ns: int, query: Any = None, key: str = ""):
        self.kind = kind
        self.name = name
        self.value = value
        self.received_ns = received_ns
        self._query = query
        self._key = key

    def reply(self, obj: Any) -> None:
        """Answers a control request with ``obj`` as JSON (once)."""
        if self.kind != "control":
            raise TypeError(f"a {self.kind} event has nobody to reply to")
        if self._query is None:
            raise RuntimeError(f"control request '{self.name}' was already answered")
        query, self._query = self._query, None
        try:
            query.reply(self._key, json.dumps(obj))
        finally:
            query.drop()  # the asker's wait ends now, not when this object is collected

    def __repr__(self) -> str:
        return f"Event(kind={self.kind!r}, name={self.name!r}, received_ns={self.received_ns})"


class Output:
    """A publisher. ``send`` numbers messages (``header.seq`` from 0) and stamps them."""

    def __init__(
        self, session: zenoh.Session, name: str, wiring: dict, hub: Optional[_Hub] = None, operator: str = ""
    ):
        self.name = name
        self.operator = operator
        self.type = wiring.get("type")
        self._hub = hub
        encoding = zenoh.Encoding.APPLICATION_CBOR
        if self.type:
            encoding = encoding.with_schema(self.type)
        # As the Rust SDK's streams: a consumer that stops reading loses messages on its own
        # link (a gap in header.seq) instead of stalling this operator's loop.
        self._publisher = session.declare_publisher(
            wiring["key"], encoding=encoding, congestion_control=zenoh.CongestionControl.DROP
        )
        self.next_seq = 0
        # As the Rust SDK: a random stream id per declared output, so that with ``seq`` it
        # names each message; a receiver that must not act twice on one command (the vehicle,
        # the arbiter) tells a replay from a new message by it.
        self.stream = secrets.randbits(64) or 1
        self.non_finite = 0

    def send(self, message: dict, stamp_ns: Optional[int] = None) -> int:
        """Publishes ``message`` (a dict of the output's type, without header); returns its seq.

        As in the Rust SDK, nothing non-finite leaves an operator: a message with a NaN or an
        infinity anywhere is counted and warned about (the 1st, 2nd, 4th… time), not sent; its
        seq is used up, so receivers see the gap. A message of a type with provenance starts its
        chain here (or carries on the one it holds) with this operator's hop."""
        return self.send_from(None, message, stamp_ns)

    def send_from(self, cause: Optional["Event"], message: dict, stamp_ns: Optional[int] = None) -> int:
        """As :meth:`send`, for a message computed from the input event ``cause``: its chain is
        the cause's (:func:`chain_of` its message) followed by this operator's hop, received when
        the cause arrived — so ``hitl-flow`` tools see where the time went through a Python
        stage as through a Rust one."""
        seq = self.next_seq
        self.next_seq += 1
        field = first_non_finite(message)
        if field is not None:
            self.non_finite += 1
            if self.non_finite & (self.non_finite - 1) == 0:
                print(
                    f" WARN output '{self.name}': not sent, {field} is not finite ({self.non_finite} such so far)",
                    file=sys.stderr,
                    flush=True,
                )
            return seq
        body = dict(message)
        stamp = stamp_ns or now_ns()
        body["header"] = {"seq": seq, "stamp_ns": stamp, "stream": self.stream}
        if self.type in CHAINED_TYPES:
            own = body.get("chain")
            if cause is not None and isinstance(cause.value, dict):
                upstream, received_ns = chain_of(cause.value), cause.received_ns
            elif isinstance(own, dict) and own.get("hops"):
                upstream, received_ns = own, 0
            else:
                upstream, received_ns = {"origin_ns": stamp, "hops": []}, 0
            hop = {"operator": self.operator, "seq": seq, "received_ns": received_ns, "sent_ns": now_ns()}
            body["chain"] = extended(upstream, hop)
        self._publisher.put(cbor2.dumps(body))
        return seq

    def wait_for_subscribers(self, timeout: float = DEFAULT_CONSUMER_WAIT_S) -> bool:
        """The start barrier: waits until a subscriber matches, at most ``timeout`` seconds
        (default :data:`DEFAULT_CONSUMER_WAIT_S`, as in the Rust SDK), or until shutdown is
        requested; whether one did (after a shutdown ``node.running`` is false)."""
        deadline = time.monotonic() + timeout
        while not self._publisher.matching_status.matching:
            if (self._hub is not None and self._hub.stopped) or time.monotonic() >= deadline:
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
        self._hub = _Hub()
        self._inputs: Dict[str, Input] = {}  # in declaration order: the events' priority
        self._controls: List[Control] = []
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        zenoh_config = wiring["zenoh"]
        text = zenoh_config if isinstance(zenoh_config, str) else json.dumps(zenoh_config)
        self.session = zenoh.open(zenoh.Config.from_json5(text))
        self._token = self.session.liveliness().declare_token(f"hitl/{self.flow}/@alive/{self.name}")
        # As every Rust node: the operator's clock, answered from Zenoh's thread, so that a
        # receiver (the vehicle, the arbiter) can tell how old what this operator stamps is.
        self._clock = self.session.declare_queryable(
            f"hitl/{self.flow}/@clock/{self.name}",
            lambda query: query.reply(query.key_expr, now_ns().to_bytes(8, "little")),
        )
        # What this operator declares, for `hitl-flow topic list` (as sdk/src/ports.rs answers).
        ports = json.dumps(
            {
                side: {
                    name: {"key": port["key"], "type": port.get("type")}
                    for name, port in (wiring.get(side) or {}).items()
                }
                for side in ("inputs", "outputs")
            }
        ).encode()
        ports_key = f"hitl/{self.flow}/@ports/{self.name}"
        # On its own key: `@ports/*` asks every operator at once.
        self._ports = self.session.declare_queryable(
            ports_key, lambda query: query.reply(ports_key, ports)
        )

    @classmethod
    def from_env(cls) -> "Node":
        return cls(wiring_from_env())

    @property
    def running(self) -> bool:
        """False once shutdown was requested (SIGINT, SIGTERM or :meth:`stop`)."""
        return not self._hub.stopped

    @running.setter
    def running(self, value: bool) -> None:
        if not value:
            self.stop()

    def stop(self) -> None:
        """Requests shutdown: every wait (``recv``, ``events``) ends at once. Any thread may call it."""
        self._hub.stop()

    def _on_signal(self, _signum: int, _frame: Any) -> None:
        # The handler runs between two bytecodes of the main thread, which may be inside the
        # hub's lock; a helper thread takes the lock instead, so the handler never waits.
        self._hub.stopped = True
        threading.Thread(target=self._hub.stop, name="hitl-shutdown", daemon=True).start()

    def input(self, name: str) -> Input:
        """The input ``name`` (declared once; asking again returns the same one). Inputs take
        part in :meth:`events` in the order they were first declared."""
        if name in self._inputs:
            return self._inputs[name]
        inputs = self.wiring.get("inputs", {})
        if name not in inputs:
            raise WiringError(f"operator '{self.name}' has no input '{name}' wired (wired: {', '.join(inputs) or 'none'})")
        declared = Input(self.session, name, inputs[name], self._hub)
        with self._hub.cond:
            self._inputs[name] = declared
        return declared

    def control(self, verb: str) -> Control:
        """Answers the control verb ``verb`` (``"estop"``, ``"policy/load"``): a queryable on
        ``hitl/<flow>/@ctl/<operator>/<verb>`` whose requests arrive as ``"control"`` events."""
        if not verb or verb.startswith("/") or verb.endswith("/") or any(c in verb for c in "*$?#@"):
            raise WiringError(f"'{verb}' is not a control verb (one or more names separated by '/')")
        for declared in self._controls:
            if declared.verb == verb:
                return declared
        declared = Control(self.session, f"hitl/{self.flow}/@ctl/{self.name}/{verb}", verb, self._hub)
        with self._hub.cond:
            self._controls.append(declared)
        return declared

    def events(self, timers: Optional[Dict[str, float]] = None) -> Iterator[Event]:
        """Every input, timer and control request as one stream of :class:`Event`.

        ``timers`` maps a name to a period in seconds (``{"tick": 0.02}``); each is first due one
        period after this call, keeps to its schedule without drift and skips the ticks a late loop
        missed instead of bursting. The wait sleeps until the first arrival, the next timer
        deadline or shutdown — no polling interval. When several sources are ready, inputs come
        first in the order they were declared with :meth:`input`, then timers in the order given,
        then control requests. A ``latest`` input yields only its newest message; an ``every``
        input yields each one. Shutdown (SIGINT, SIGTERM, :meth:`stop`) ends the iteration at once.
        """
        schedule = []  # [name, period, next deadline (monotonic)]
        start = time.monotonic()
        for name, period in (timers or {}).items():
            if isinstance(period, bool) or not isinstance(period, (int, float)) or not 0 < period < math.inf:
                raise ValueError(f"timer '{name}': the period must be a positive number of seconds, not {period!r}")
            schedule.append([name, float(period), start + float(period)])
        return self._events(schedule)

    def _events(self, schedule: list) -> Iterator[Event]:
        hub = self._hub
        while True:
            with hub.cond:
                while True:
                    if hub.stopped:
                        return
                    ready = self._first_ready(schedule)
                    if ready is not None:
                        break
                    wake = min((entry[2] for entry in schedule), default=None)
                    hub.cond.wait(None if wake is None else max(0.0, wake - time.monotonic()))
            kind, source, arrival = ready
            if kind == "input":
                message = source._decode(arrival[0])
                if message is not None:
                    yield Event("input", source.name, message, arrival[1])
            elif kind == "timer":
                yield Event("timer", source, None, arrival)
            else:
                query, received_ns = arrival
                payload = query.payload
                yield Event("control", source.verb, b"" if payload is None else payload.to_bytes(), received_ns, query, source.key)

    def _first_ready(self, schedule: list) -> Optional[tuple]:
        """The first ready source in priority order; call with the hub's lock held."""
        for declared in self._inputs.values():
            arrival = declared._take()
            if arrival is not None:
                return ("input", declared, arrival)
        now = time.monotonic()
        for entry in schedule:
            if entry[2] <= now:
                entry[2] += entry[1]
                if entry[2] <= now:
                    entry[2] = now + entry[1]  # skip what a late loop missed
                return ("timer", entry[0], time.time_ns())
        for declared in self._controls:
            arrival = declared._take()
            if arrival is not None:
                return ("control", declared, arrival)
        return None

    def output(self, name: str) -> Output:
        outputs = self.wiring.get("outputs", {})
        if name not in outputs:
            raise WiringError(
                f"operator '{self.name}' has no output '{name}' (declared: {', '.join(outputs) or 'none'}); "
                "declare it under `outputs:` in the dataflow"
            )
        return Output(self.session, name, outputs[name], self._hub, operator=self.name)

    def close(self) -> None:
        self._hub.stop()  # frees any callback blocked on a full queue before Zenoh shuts down
        self._clock.undeclare()
        self._token.undeclare()
        self.session.close()

    def __enter__(self) -> "Node":
        return self

    def __exit__(self, *_exc: Any) -> None:
        self.close()
