# The embedded default: a simulated quadrotor flies to an AprilTag with an ONNX policy, the real
# AprilTag detector and the real ONNX Runtime working on every frame (thesis §5.2.3). Episodes
# start from the evaluation poses, which the shipped policy never saw in training.
#   hitl-flow up dataflows/sim-goto-tag.yaml --episodes 20
#   hitl-flow policy load sim-goto-tag/policy my-model.onnx   # hot-swap while it flies
# Until the arbiter lands, the policy commands the vehicle directly.
name: sim-goto-tag
operators:
  sim:
    op: sim
    inputs:
      command: policy/command
      episode: task/episode
    params:
      world: ../configs/worlds/goto-tag.yaml
      spawn_set: eval
      seed: 7
  apriltag:
    op: apriltag
    inputs: { image: sim/image }
  policy:
    op: policy
    inputs: { features: apriltag/features }
    params:
      model: ../policies/goto-tag.onnx
  task:
    op: task
    inputs:
      features: apriltag/features
      state: sim/state
