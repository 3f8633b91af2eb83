# Fly the simulated quadrotor yourself, with a gamepad or the keyboard (docs/teleop.md), and
# hand over to the policy with the deadman: the policy flies while you hold it (keyboard: Space
# toggles it), and any stick past the override threshold takes control back at once.
# Start an episode with the start button (keyboard: Enter), end it with end (Backspace);
# e-stop is the chord (keyboard: Esc), reset with `hitl-flow estop sim-teleop --reset`.
# Every flight is recorded (dataflows/recordings/<date-time>-sim-teleop/, docs/recording.md);
# `--view` shows it live in Foxglove (docs/view.md).
#   hitl-flow up dataflows/sim-teleop.yaml --view
name: sim-teleop
operators:
  sim:
    op: sim
    inputs:
      command: arbiter/command
      episode: arbiter/episode
    params:
      world: ../configs/worlds/goto-tag.yaml
      spawn_set: eval
      seed: 11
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
  teleop:
    op: teleop
    params:
      device: auto
  arbiter:
    op: arbiter
    critical: true
    inputs:
      human: teleop/human
      policy: policy/action
      vehicle: sim/state
      task: task/status
      # The recorder's acknowledgement: Sleep waits until the last episode is on disk.
      saved: recorder/saved
    params:
      episode_kind: rollout
  recorder:
    op: recorder
    inputs: { all: "**" }      # every output of the flow
    restart: on-failure
    params: { dir: recordings }
