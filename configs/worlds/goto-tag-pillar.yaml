# The pillar room for the experiments (docs/sim-goto-tag.md, "The pillar world"): the hard
# world's room and gusts with a wider pillar, but every start shows the tag — a start is drawn again from
# the same seeded stream until the camera model sees all four corners 4 px inside the frame and
# no part of the tag behind the pillar (`tag_in_view`), as the thesis only flew starts "within the
# initial field of view" (§5.2.3). Starts turn up to 22° away from the tag, so it starts
# anywhere across the image, and from behind the pillar's shadow no start is drawn at all: what
# decides an episode is how the policy flies round the pillar, not whether it saw the tag.
# Tuned on the expert and on ten demonstrations alone (docs/sim-goto-tag.md has the table:
# the expert 95 %, ten demonstrations 49-57 %), to be frozen before any intervention arm flies:
# once frozen, a change voids every measured figure of the experiments.
# Units: metres, degrees. World frame: x towards the tag wall, y to the left, z up.
arena:
  x_m: [-1.0, 7.0]
  y_m: [-3.5, 3.5]        # wider than the hard world's: a detour round the pillar has room
  z_m: [0.0, 3.0]
target:
  family: tag36h11
  id: 0
  size_m: 0.5
  position_m: [7.0, 0.0, 1.2]
  facing_deg: 180
obstacles:
  # The pillar, floor to ceiling, on the tag's axis: 1.3 m wide, 0.4 m from the start area.
  # No boxes by the walls (the hard world's): they caught the expert's detours, not the policy.
  - { min_m: [2.9, -0.65, 0.0], max_m: [3.6, 0.65, 3.0] }
spawn:
  x_m: [0.5, 2.5]
  y_m: [-2.2, 2.2]
  z_m: 1.2
  cell_m: 0.5
  yaw_jitter_deg: 2
  yaw_offset_deg: [0, 22]   # turned up to this far away from the tag, left or right at random
  tag_in_view: true         # only starts from which the camera sees the whole tag
vehicle:
  radius_m: 0.2
  max_velocity_m_s: [1.5, 1.5, 1.0]
  max_yaw_rate_deg_s: 90
  response_time_s: 0.25
gusts:
  rate_hz: 0.6
  peak_m_s: [0.6, 1.3]
  duration_s: [1.0, 2.5]
