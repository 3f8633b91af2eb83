"""A Python operator: receives ticks, sends each with its count doubled (and checks nothing).

Wire it in a dataflow as `run: [python3, examples/python/doubler.py]` with input `tick` and
`outputs: { tick: Tick }`; see docs/operators.md.
"""

from hitl_flow import Node, log

with Node.from_env() as node:
    out = node.output("tick")
    out.wait_for_subscribers(timeout=10.0)  # downstream first, so nothing sent is lost
    ticks = node.input("tick")
    while node.running:
        tick = ticks.recv(timeout=0.1)
        if tick is not None:
            out.send({"count": tick["count"] * node.params.get("factor", 2), "payload": tick.get("payload", b"")})
    log(node.name, f"relayed {out.next_seq} ticks")
