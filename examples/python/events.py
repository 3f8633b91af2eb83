"""A Python operator with an event loop: relays every tick it receives and, on a timer, reports
how many it relayed and the worst delay from a tick's stamp to its arrival here.

Wire it in a dataflow as `run: [python3, examples/python/events.py]` with input `tick`,
`outputs: { tick: Tick }` and optionally `params: { report_every_s: 1.0 }`; see docs/operators.md.
"""

from hitl_flow import Node, log

with Node.from_env() as node:
    out = node.output("tick")
    out.wait_for_subscribers(timeout=10.0)  # downstream first, so nothing sent is lost
    node.input("tick")
    reports, worst_delay_ms = 0, 0.0
    for event in node.events(timers={"report": node.params.get("report_every_s", 1.0)}):
        if event.kind == "input":
            tick = event.value
            worst_delay_ms = max(worst_delay_ms, (event.received_ns - tick["header"]["stamp_ns"]) / 1e6)
            out.send({"count": tick["count"], "payload": tick.get("payload", b"")})
        elif event.kind == "timer":
            reports += 1
            log(node.name, f"{out.next_seq} ticks relayed, worst delay {worst_delay_ms:.1f} ms")
    log(node.name, f"done: relayed {out.next_seq} ticks, {reports} reports")
