# A Parrot Anafi flown from this machine over its Wi-Fi (192.168.42.1), the thesis's set-up
# (ch. 5): the drone's video through the AprilTag detector to the policy, a human at the
# gamepad or keyboard holding the deadman (docs/teleop.md), every flight recorded. Olympe runs
# in its own environment (docs/devices/anafi.md):
#   scripts/setup --with anafi
#   hitl-flow up dataflows/devices/anafi-goto-tag.yaml --view
# Parrot's Sphinx simulator instead of the drone: --set anafi.ip=10.202.0.1
# The shipped policy was trained in the sim on the sim's camera: collect demonstrations with
# this flow (recorder below, docs/recording.md) and train on them before letting it fly.
# E-stop: the chord (keyboard: Esc) or `hitl-flow estop anafi-goto-tag`; it lands the drone.
name: anafi-goto-tag
operators:
  anafi:
    op: anafi
    critical: true
    inputs:
      command: arbiter/command
      episode: arbiter/episode
    params:
      python: ../../.venv-olympe/bin/python
      ip: 192.168.42.1
      # An episode's start takes off (the arbiter's TakingOff); without this the drone is taken
      # off by hand and the flow flies it from the air.
      allow_takeoff: true
      command_timeout_s: 0.5
      land_timeout_s: 5.0
      limits: { horizontal_m_s: 1.0, vertical_m_s: 0.5, yaw_rate_rad_s: 0.6 }
  apriltag:
    op: apriltag
    inputs: { image: anafi/image }
  policy:
    op: policy
    inputs: { features: apriltag/features }
    params:
      model: ../../policies/goto-tag.onnx
  task:
    op: task
    inputs:
      episode: arbiter/episode
      features: apriltag/features
      state: anafi/state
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
      vehicle: anafi/state
      task: task/status
      saved: recorder/saved
    params:
      episode_kind: demonstration
  recorder:
    op: recorder
    inputs: { all: "**" }
    restart: on-failure
    params: { dir: ../recordings }
