# Fly the simulated quadrotor yourself while an eye tracker records where you look — the
# thesis's set-up (ch. 4): the first-person view on the screen, the tracker's gaze over LSL
# (docs/devices/gaze.md), labelled by the gaze filter and recorded beside the flight, for
# training with gaze. Flying is as in sim-teleop.yaml (docs/teleop.md).
#
# Start the tracker's LSL bridge (a stream of type Gaze, normalised screen coordinates) with the
# same liblsl config, show the camera full screen (`--view`, Foxglove's image panel maximised) or
# set `window` below to where it is on your screen, then:
#   hitl-flow up dataflows/sim-teleop-gaze.yaml --view
# Without a tracker the gaze source waits for one (one line), and the rest flies as usual.
name: sim-teleop-gaze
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
  gaze:
    run: [../.venv/bin/python, ../operators/gaze/gaze.py]
    outputs: { raw: Gaze }
    check: true                                   # `hitl-flow check` asks it about its params
    restart: on-failure
    params:
      source: "lsl:"                              # the first stream of type Gaze
      lsl_config: ../configs/lsl/loopback.cfg     # LSL on this machine only
      screen: { width_px: 1920, height_px: 1080 } # the thesis's 23.8" display
      # window: { x: 0, y: 0, width: 1920, height: 1080 }   # where the camera is shown (and
      #                                                      # the same in gaze_filter)
  gaze_filter:
    op: gaze_filter
    inputs: { raw: gaze/raw }
    params:
      screen: { width_px: 1920, height_px: 1080, diagonal_in: 23.8 }
      distance_cm: 61                             # eye to screen
  recorder:
    op: recorder
    inputs: { all: "**" }      # every output of the flow
    restart: on-failure
    params: { dir: recordings }
