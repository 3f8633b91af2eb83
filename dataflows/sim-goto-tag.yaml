# The embedded default: a simulated quadrotor flies to an AprilTag with an ONNX policy, the real
# AprilTag detector and the real ONNX Runtime working on every frame (thesis §5.2.3), through the
# arbiter: the policy drives only while the scripted human (expert) holds the deadman, and the
# human takes over when the policy drifts and hands back once lined up (thesis §5.3). Episodes
# start from the evaluation poses, which the shipped policy never saw in training. Every run is
# recorded (docs/recording.md): dataflows/recordings/<date-time>-sim-goto-tag/, one MCAP file per
# episode, open them in Foxglove.
#   hitl-flow up dataflows/sim-goto-tag.yaml --episodes 20
#   hitl-flow policy load sim-goto-tag/policy my-model.onnx   # hot-swap while it flies
#   hitl-flow estop sim-goto-tag                               # land it now (--reset to resume)
name: sim-goto-tag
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
      # The arbiter commands at 50 Hz: five missed commands mean its link is gone.
      command_timeout_s: 0.1
      land_timeout_s: 3.0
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
      episode: arbiter/episode
      features: apriltag/features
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
      # The recorder's acknowledgement: Sleep waits until the last episode is on disk.
      saved: recorder/saved
    params:
      episode_kind: rollout
      auto_start_s: 0.5
  recorder:
    op: recorder
    inputs: { all: "**" }      # every output of the flow
    restart: on-failure
    params: { dir: recordings }
