# Collect demonstrations: the scripted human (expert) flies the simulated quadrotor to the tag
# from the training start poses, through the arbiter in demonstration episodes, while
# training/collect.py pairs each tag feature vector with the sticks. `training/run` drives this
# flow; by hand:
#   hitl-flow up dataflows/sim-collect.yaml --episodes 30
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
    params:
      episode_kind: demonstration
      auto_start_s: 0.5
  collect:
    run: [../.venv/bin/python, ../training/collect.py]
    inputs:
      features: apriltag/features
      human: expert/human
      episode: arbiter/episode
    params:
      out: ../target/demos/demos.npz
