# Any gamepad gilrs maps to its standard layout (PlayStation, Switch Pro, 8BitDo, Logitech, …):
# the thesis stick layout (§4.3.4) on buttons every such pad has. The deadman is the right
# shoulder button (R1 / RB), not the trigger, because some pads report no trigger or only a
# digital one. Use it with `mapping: configs/gamepads/generic.yaml` (relative to the dataflow).
axes:
  forward: { axis: right_stick_y }               # push up: fly forward
  left: { axis: right_stick_x, invert: true }    # push left: slide left
  up: { axis: left_stick_y }                     # push up: climb
  yaw: { axis: left_stick_x, invert: true }      # push left: turn left (counter-clockwise)
buttons:
  deadman: right_trigger                         # R1 / RB, held
  start_episode: start                           # Start / Options / +
  end_episode: east                              # Circle / B / A (Nintendo: the east button)
  estop: [left_trigger, right_trigger, select]   # L1 + R1 + Select / Share / −, all held together
