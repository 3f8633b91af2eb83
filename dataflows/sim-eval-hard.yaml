# The policy alone on the hard world's evaluation starts (configs/worlds/goto-tag-hard.yaml: a
# pillar between the start area and the tag, starts turned away from it, gusts): rollouts in which
# the scripted human holds the deadman but never takes over (expert `supervise: false`), so every
# outcome is the policy's own. Recorded; `hitl-flow metrics` on the run gives its completion.
#   hitl-flow up dataflows/sim-eval-hard.yaml --episodes 20
#   hitl-flow policy load sim-eval-hard/policy my-model.onnx   # or swap the model in
name: sim-eval-hard
operators:
  sim:
    op: sim
    inputs:
      command: arbiter/command
      episode: arbiter/episode
    params:
      world: ../configs/worlds/goto-tag-hard.yaml
      spawn_set: eval
      seed: 7
      command_timeout_s: 0.1
      land_timeout_s: 3.0
  apriltag:
    op: apriltag
    inputs: { image: sim/image }
  policy:
    op: policy
    inputs: { features: apriltag/features }
    params:
      model: ../policies/goto-tag-hard-5demos.onnx   # from 5 demonstrations (sim-collect-hard)
  task:
    op: task
    inputs:
      episode: arbiter/episode
      features: apriltag/features
      state: sim/state
    params:
      # Going round the pillar hides the tag for a moment; turning to find it takes one too.
      lost_timeout_s: 3.0
      timeout_s: 30.0
  expert:
    op: expert
    inputs:
      pose: sim/pose
      target: sim/target
      episode: arbiter/episode
      obstacle: sim/obstacle
    params:
      supervise: false        # hold the deadman, never take over: the policy's outcomes alone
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
