# The experiments' flow (docs/sim-goto-tag.md, "The pillar world"): the pillar world, on the sim's
# clock and without pixels (the tag as the sim's camera model sees it, `sim/features`), so a
# 40-start evaluation takes seconds. One file for each part of an experiment, chosen with vars:
#   demonstrations:  --var kind=demonstration --var set=train --var seed=1000
#   the policy alone: (the defaults) --var model=my.onnx            evaluation starts, seed 7
#   under the loop:  --var set=train --var seed=2000 --var supervise=true --var model=…
#   the expert alone: --var kind=demonstration                       its completion is the ceiling
# In a demonstration the expert flies throughout (the policy's answers are not used); in a
# rollout the policy flies while the expert holds the deadman, and with supervise=true the
# expert takes over beyond 15° or within 1.2 m of an obstacle and hands back, as on the hard
# world (dataflows/sim-goto-tag-hard.yaml says why those thresholds).
#   hitl-flow up dataflows/sim-pillar.yaml --var kind=demonstration --episodes 40
name: sim-pillar
vars:
  clock: sim
  world: ../configs/worlds/goto-tag-pillar.yaml
  kind: rollout
  set: eval
  seed: 7
  model: ../policies/goto-tag-hard-5demos.onnx
  supervise: false
  dir: recordings
clock: ${clock}
operators:
  sim:
    op: sim
    inputs:
      command: arbiter/command
      episode: arbiter/episode
    params:
      world: ${world}
      spawn_set: ${set}
      seed: ${seed}
      render: false
      features: {}
      command_timeout_s: 0.1
      land_timeout_s: 3.0
  policy:
    op: policy
    inputs: { features: sim/features }
    params:
      model: ${model}
  task:
    op: task
    inputs:
      episode: arbiter/episode
      features: sim/features
      state: sim/state
    params:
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
      supervise: ${supervise}
      takeover_bearing_deg: 15
      takeover_obstacle_m: 1.2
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
      episode_kind: ${kind}
      auto_start_s: 0.5
  recorder:
    op: recorder
    inputs: { all: "**" }
    restart: on-failure
    params: { dir: "${dir}" }
