# The goto-tag flow on the hard world (configs/worlds/goto-tag-hard.yaml: a pillar between the
# start area and the tag, starts turned away from it, gusts). As dataflows/sim-goto-tag.yaml: the
# policy flies rollouts from the evaluation starts through the arbiter, the scripted human
# supervises — takes over when the policy drifts or nears an obstacle, and hands back — and every
# run is recorded, so this is the flow hitl-train loop learns from (docs/sim-goto-tag.md,
# "The hard world"). The policy alone, with no one taking over: dataflows/sim-eval-hard.yaml.
#   hitl-flow up dataflows/sim-goto-tag-hard.yaml --episodes 20
#   hitl-flow policy load sim-goto-tag-hard/policy my-model.onnx   # hot-swap while it flies
name: sim-goto-tag-hard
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
  policy:
    op: policy
    inputs: { features: apriltag/features }
    params:
      model: ../policies/goto-tag-hard-5demos.onnx   # from 5 demonstrations (sim-collect-hard)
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
    params:
      # Supervising on this world: the defaults (25°, 0.6 m) suit the easy room, but here the
      # policy is still flying at the pillar when 0.6 m is reached and collides before the
      # pilot's reaction and the vehicle's lag let it stop, and a slide into the side wall turns
      # the tag less than 25° off the nose; every start looks 18° away or more, so the pilot
      # also lines up at each start and hands back.
      takeover_bearing_deg: 15
      takeover_obstacle_m: 1.2
  arbiter:
    op: arbiter
    critical: true
    inputs:
      human: expert/human
      policy: policy/action
      vehicle: sim/state
      task: task/status
      saved: recorder/saved
    params:
      episode_kind: rollout
      auto_start_s: 0.5
  recorder:
    op: recorder
    inputs: { all: "**" }
    restart: on-failure
    params: { dir: recordings }
