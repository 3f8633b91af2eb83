# The embedded default (sim-goto-tag.yaml) with a third-party simulator under the vehicle: PyFlyt's
# QuadX on pybullet moves it and pybullet draws its camera, while the sim keeps everything else —
# commands, the watchdog, the e-stop, episodes from the same evaluation poses, collisions — and
# every other operator, the policy included, is the same (docs/devices/pyflyt.md). The camera is
# 320×240 with the same field of view as the builtin's 640×480 (fx = fy = 250): the tag's
# features are normalised by the image size, so the policy sees the same numbers.
#   scripts/setup --with pyflyt        # PyFlyt and pybullet in .venv-pyflyt
#   hitl-flow up dataflows/pyflyt-goto-tag.yaml --episodes 20
name: pyflyt-goto-tag
operators:
  sim:
    op: sim
    inputs:
      command: arbiter/command
      episode: arbiter/episode
    params:
      world: ../configs/worlds/goto-tag.yaml
      engine:
        pyflyt:
          python: ../.venv-pyflyt/bin/python
      camera: { width: 320, height: 240, fx: 250, fy: 250 }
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
