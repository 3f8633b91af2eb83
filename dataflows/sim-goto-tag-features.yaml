# The embedded default without pixels: the sim draws no frames (`render: false`) and the policy
# and the task read the tag as the sim's camera model sees it (`sim/features`: the corners
# projected through the same pinhole camera, kept where the AprilTag detector would find the
# tag, with its corner noise; docs/sim-goto-tag.md, "Without pixels"). The same policy file and
# the same arbiter as dataflows/sim-goto-tag.yaml; 0.41× its CPU (docs/benchmarks.md), for
# experiments that need no pixels.
# It runs on the sim's clock (`clock: sim`, docs/flow-time.md): fixed 20 ms steps, each begun once
# every operator has handled the last, as fast as the machine goes; `--var clock=wall` flies the
# same flow in real time.
#   hitl-flow up dataflows/sim-goto-tag-features.yaml --episodes 20
name: sim-goto-tag-features
vars:
  clock: sim
clock: ${clock}
operators:
  sim:
    op: sim
    inputs:
      command: arbiter/command
      episode: arbiter/episode
    params:
      world: ../configs/worlds/goto-tag.yaml
      spawn_set: eval
      seed: 7
      render: false
      features: {}           # the camera model's defaults (docs/sim-goto-tag.md)
      # The arbiter commands at 50 Hz: five missed commands mean its link is gone.
      command_timeout_s: 0.1
      land_timeout_s: 3.0
  policy:
    op: policy
    inputs: { features: sim/features }
    params:
      model: ../policies/goto-tag.onnx
  task:
    op: task
    inputs:
      episode: arbiter/episode
      features: sim/features
      state: sim/state
  expert:
    op: expert
    inputs:
      pose: sim/pose
      target: sim/target
      episode: arbiter/episode
      obstacle: sim/obstacle
  arbiter:
    op: arbiter
    critical: true
    inputs:
      human: expert/human
      policy: policy/action
      vehicle: sim/state
      task: task/status
      saved: recorder/saved
    params:
      episode_kind: rollout
      auto_start_s: 0.5
  recorder:
    op: recorder
    inputs: { all: "**" }
    restart: on-failure
    params: { dir: recordings }
