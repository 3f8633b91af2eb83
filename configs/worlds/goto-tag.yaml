# The Go-To-Target room of the thesis hardware experiment (§5.2.3): one tag36h11 on the far wall,
# the vehicle starts somewhere in front of it with the tag in view. Units: metres, degrees.
# World frame: x towards the tag wall, y to the left, z up; yaw 0 looks along +x.
arena:
  x_m: [-1.0, 6.0]
  y_m: [-3.0, 3.0]
  z_m: [0.0, 3.0]
target:
  family: tag36h11
  id: 0
  size_m: 0.5              # edge of the black square (the AprilTag convention)
  position_m: [6.0, 0.0, 1.2]
  facing_deg: 180          # the tag looks back along -x, into the room
obstacles:                 # axis-aligned boxes; touching one is a collision
  - { min_m: [3.2, 2.2, 0.0], max_m: [3.8, 3.0, 2.2] }
  - { min_m: [3.2, -3.0, 0.0], max_m: [3.8, -2.2, 2.2] }
spawn:
  x_m: [0.5, 3.0]
  y_m: [-1.5, 1.5]
  z_m: 1.2
  cell_m: 0.5              # cells alternate train/eval like a checkerboard: the sets never overlap
  yaw_jitter_deg: 15       # around the heading that faces the tag
vehicle:
  radius_m: 0.2
  max_velocity_m_s: [1.5, 1.5, 1.0]   # vx, vy, vz (body frame)
  max_yaw_rate_deg_s: 90
  response_time_s: 0.25    # first-order time constant from setpoint to velocity
