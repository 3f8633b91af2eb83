# Demonstrations on the hard world (configs/worlds/goto-tag-hard.yaml: a pillar between the start
# area and the tag, starts turned away from it, gusts): the scripted human (expert) flies from the
# training starts, going round the pillar on ground truth, and the recorder keeps every episode
# for training (docs/sim-goto-tag.md, "The hard world").
#   hitl-flow up dataflows/sim-collect-hard.yaml --episodes 5
#   hitl-flow metrics dataflows/recordings/latest-sim-collect-hard   # or the run's directory
name: sim-collect-hard
operators:
  sim:
    op: sim
    inputs:
      command: arbiter/command
      episode: arbiter/episode
    params:
      world: ../configs/worlds/goto-tag-hard.yaml
      spawn_set: train
      seed: 1
      command_timeout_s: 0.1
      land_timeout_s: 3.0
  apriltag:
    op: apriltag
    inputs: { image: sim/image }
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
  arbiter:
    op: arbiter
    critical: true
    inputs:
      human: expert/human
      vehicle: sim/state
      task: task/status
      saved: recorder/saved
    params:
      episode_kind: demonstration
      auto_start_s: 0.5
  recorder:
    op: recorder
    inputs: { all: "**" }
    restart: on-failure
    params: { dir: recordings }
