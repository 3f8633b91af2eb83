# Xbox controller (Xbox One, Series, 360) in the thesis layout (§4.3.4): left stick = climb and
# yaw, right stick = forward and sideways. teleop's built-in default is this file.
# Names are gilrs's standard layout; docs/teleop.md has every name with its Xbox and PlayStation
# label. gilrs reports a stick's x positive to the right and its y positive when pushed up.
axes:
  forward: { axis: right_stick_y }               # push up: fly forward
  left: { axis: right_stick_x, invert: true }    # push left: slide left
  up: { axis: left_stick_y }                     # push up: climb
  yaw: { axis: left_stick_x, invert: true }      # push left: turn left (counter-clockwise)
buttons:
  deadman: right_trigger2                        # RT, held (an analog trigger counts from 3/4 pulled)
  start_episode: start                           # Menu (≡)
  end_episode: east                              # B
  estop: [left_trigger, right_trigger, select]   # LB + RB + View (⧉), all held together
