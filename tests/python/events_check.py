"""Checks Node.events() of the Python SDK over a real (local) Zenoh session: priority when
several sources are ready, latest-only and every-message inputs, drift-free timers that skip
missed ticks, control requests answered as JSON, and shutdown (stop() and SIGTERM) ending a
blocked wait. Run by tests/python_events.rs; prints "events_check: ok" on success."""

import json
import os
import signal
import threading
import time

import cbor2
import zenoh

from hitl_flow import Node

ZENOH = {"mode": "peer", "listen": {"endpoints": ["tcp/127.0.0.1:0"]}, "scouting": {"multicast": {"enabled": False}}}


def wiring(name):
    return {
        "flow": "check",
        "operator": name,
        "zenoh": ZENOH,
        "inputs": {
            "a": {"key": f"hitl/check/{name}-src/a", "mode": "every", "queue": 16},
            "b": {"key": f"hitl/check/{name}-src/b", "mode": "latest"},
        },
        "outputs": {},
    }


def put(node, port, count):
    # A local put reaches the local subscriber before put() returns.
    node.session.put(f"hitl/check/{node.name}-src/{port}", cbor2.dumps({"count": count, "header": {"seq": count, "stamp_ns": 0}}))


def wait_until_blocked(node):
    """Returns once the node's loop waits on its condition (the event this check needs)."""
    cond = node._hub.cond
    while True:
        with cond:
            if cond._waiters:
                return
        time.sleep(0.001)


def check_priority_and_timers():
    node = Node(wiring("prio"))
    a, b = node.input("a"), node.input("b")  # a first: a wins over b
    assert node.input("a") is a, "declaring an input twice returns the same one"
    estop = node.control("estop")
    before_ns = time.time_ns()
    t0 = time.monotonic()
    events = node.events(timers={"beat": 0.2})
    replies = node.session.get(
        "hitl/check/@ctl/*/estop",
        payload=b'{"reset": false}',
        target=zenoh.QueryTarget.ALL,
        consolidation=zenoh.ConsolidationMode.NONE,
        timeout=10.0,
    )
    with node._hub.cond:  # the request has arrived
        node._hub.cond.wait_for(lambda: estop._pending, timeout=10.0)
    put(node, "b", 1)
    put(node, "b", 2)  # latest-only: replaces 1
    put(node, "a", 1)
    put(node, "a", 2)  # every: queued behind 1
    # Past the timer's first deadline: an input, the timer and a request are all ready now.
    time.sleep(max(0.0, t0 + 0.25 - time.monotonic()))
    got = [next(events) for _ in range(5)]
    seen = [(e.kind, e.name, e.value["count"] if e.kind == "input" else e.value) for e in got]
    assert seen == [
        ("input", "a", 1),
        ("input", "a", 2),
        ("input", "b", 2),
        ("timer", "beat", None),
        ("control", "estop", b'{"reset": false}'),
    ], seen
    after_ns = time.time_ns()
    assert all(before_ns <= e.received_ns <= after_ns for e in got), [e.received_ns for e in got]
    assert got[0].received_ns <= got[3].received_ns, "inputs arrived before the timer fired"
    try:
        got[0].reply({})
        raise AssertionError("an input event accepted a reply")
    except TypeError:
        pass
    got[4].reply({"ok": True, "operator": node.name, "state": "EStop"})
    answers = [json.loads(r.ok.payload.to_string()) for r in replies]
    assert answers == [{"ok": True, "operator": "prio", "state": "EStop"}], answers

    # Drift-free: the second tick is due 0.4 s after the start, not 0.2 s after the late first.
    second = next(events)
    assert (second.kind, second.name) == ("timer", "beat"), second
    assert time.monotonic() - t0 >= 0.4 - 1e-3
    # A late loop gets one tick for everything it missed, then the period again (no burst).
    time.sleep(0.65)
    late = next(events)
    late_at = time.monotonic()
    following = next(events)
    assert (late.kind, following.kind) == ("timer", "timer")
    assert time.monotonic() - late_at >= 0.2 - 1e-3, "missed ticks came in a burst"

    # The old API still reads the same inputs.
    put(node, "a", 3)
    assert a.recv(timeout=5.0)["count"] == 3
    assert b.recv(timeout=0.0) is None

    # stop() from another thread ends a blocked iteration at once.
    quiet = node.events()
    stopper = threading.Thread(target=lambda: (wait_until_blocked(node), node.stop()))
    stopper.start()
    assert list(quiet) == []
    stopper.join()
    assert not node.running
    assert a.recv() is None, "recv returns at shutdown"
    node.close()


def check_sigterm():
    node = Node(wiring("sig"))
    node.input("a")
    sender = threading.Thread(target=lambda: (wait_until_blocked(node), os.kill(os.getpid(), signal.SIGTERM)))
    sender.start()
    assert list(node.events()) == []
    sender.join()
    assert not node.running
    node.close()


check_priority_and_timers()
check_sigterm()
print("events_check: ok", flush=True)
