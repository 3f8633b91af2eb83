# The scripted expert alone on the hard world's evaluation starts (configs/worlds/goto-tag-hard.yaml:
# a pillar between the start area and the tag, starts turned away from it, gusts): how well the
# teacher flies the test that policies are measured on. Demonstration episodes, recorded.
#   hitl-flow up dataflows/sim-expert-hard.yaml --episodes 20
#   hitl-flow metrics dataflows/recordings/<run>-sim-expert-hard
name: sim-expert-hard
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
