# Collect demonstrations: the scripted human (expert) flies the simulated quadrotor to the tag
# from the training start poses while the recorder-to-be (training/collect.py) pairs each tag
# feature vector with the sticks. `training/run` drives this flow; by hand:
#   hitl-flow up dataflows/sim-collect.yaml --episodes 30
name: sim-collect
operators:
  sim:
    op: sim
    inputs:
      command: expert/command
      episode: task/episode
    params:
      world: ../configs/worlds/goto-tag.yaml
      spawn_set: train
      seed: 1
  apriltag:
    op: apriltag
    inputs: { image: sim/image }
  task:
    op: task
    inputs:
      features: apriltag/features
      state: sim/state
  expert:
    op: expert
    inputs:
      pose: sim/pose
      target: sim/target
      episode: task/episode
  collect:
    run: [../.venv/bin/python, ../training/collect.py]
    inputs:
      features: apriltag/features
      human: expert/human
      episode: task/episode
    params:
      out: ../target/demos/demos.npz
