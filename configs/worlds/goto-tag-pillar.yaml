# The pillar room for the experiments (docs/sim-goto-tag.md, "The pillar world"): the hard
# world's pillar, boxes and gusts, but every start shows the tag — a start is drawn again from
# the same seeded stream until the camera model sees all four corners 4 px inside the frame and
# no part of the tag behind the pillar (`tag_in_view`), as the thesis only flew starts "within the
# initial field of view" (§5.2.3). Starts turn up to 22° away from the tag, so it starts
# anywhere across the image, and from behind the pillar's shadow no start is drawn at all: what
# decides an episode is how the policy flies round the pillar, not whether it saw the tag.
# Units: metres, degrees. World frame: x towards the tag wall, y to the left, z up.
arena:
  x_m: [-1.0, 7.0]
  y_m: [-3.0, 3.0]
  z_m: [0.0, 3.0]
target:
  family: tag36h11
  id: 0
  size_m: 0.5
  position_m: [7.0, 0.0, 1.2]
  facing_deg: 180
obstacles:
  - { min_m: [3.0, -0.35, 0.0], max_m: [3.5, 0.35, 3.0] }    # the pillar, floor to ceiling, on the tag's axis
  - { min_m: [4.8, 2.2, 0.0], max_m: [5.4, 3.0, 2.2] }     # boxes along the side walls
  - { min_m: [4.8, -3.0, 0.0], max_m: [5.4, -2.2, 2.2] }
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
