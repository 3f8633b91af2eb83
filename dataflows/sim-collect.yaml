# Collect demonstrations: the scripted human (expert) flies the simulated quadrotor to the tag
# from the training start poses, through the arbiter in demonstration episodes, and the recorder
# writes every run to dataflows/recordings/<date-time>-sim-collect/ (docs/recording.md).
# `training/run` drives this flow and fits the policy on the run; by hand (docs/training.md):
#   hitl-flow up dataflows/sim-collect.yaml --episodes 30
#   hitl-train fit dataflows/recordings/<date-time>-sim-collect --out my-policy.onnx
name: sim-collect
operators:
  sim:
    op: sim
    inputs:
      command: arbiter/command
      episode: arbiter/episode
    params:
      world: ../configs/worlds/goto-tag.yaml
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
  expert:
    op: expert
    inputs:
      pose: sim/pose
      target: sim/target
      episode: arbiter/episode
  arbiter:
    op: arbiter
    critical: true
    inputs:
      human: expert/human
      vehicle: sim/state
      task: task/status
      # The recorder's acknowledgement: Sleep waits until the last episode is on disk.
      saved: recorder/saved
    params:
      episode_kind: demonstration
      auto_start_s: 0.5
  recorder:
    op: recorder
    inputs: { all: "**" }      # every output of the flow
    restart: on-failure
    params: { dir: recordings }
