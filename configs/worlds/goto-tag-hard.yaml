# The hard Go-To-Target room: the same tag, but a pillar stands between the start area and the
# tag, starts look away from the tag (often with it out of view), and gusts push the vehicle.
# The scripted expert still reaches the tag from nearly every start; a policy trained on a few
# demonstrations does not (docs/sim-goto-tag.md, "The hard world"). Units: metres, degrees.
# World frame: x towards the tag wall, y to the left, z up; yaw 0 looks along +x.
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
  yaw_offset_deg: [20, 31]  # turned this far away from the tag, left or right at random
vehicle:
  radius_m: 0.2
  max_velocity_m_s: [1.5, 1.5, 1.0]
  max_yaw_rate_deg_s: 90
  response_time_s: 0.25
gusts:                      # a seeded random wind, the same for a seed and episode on every run
  rate_hz: 0.6              # gust onsets per second, on average
  peak_m_s: [0.6, 1.3]      # each gust's peak push over the ground
  duration_s: [1.0, 2.5]    # each gust's length; it rises and falls smoothly
