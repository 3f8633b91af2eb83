# The smallest flow: a ticker → a relay → a sink that checks every tick arrives, in order.
# Run: hitl-flow up dataflows/example.yaml   (Ctrl-C stops it in order)
name: example
operators:
  ticker:
    op: ticker
    params: { rate_hz: 100 }
  relay:
    op: relay
    inputs: { tick: ticker/tick }
  sink:
    op: sink
    inputs: { tick: relay/tick }
    params: { report_every_s: 2.0 }
