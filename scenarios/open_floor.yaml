# Open floor: no obstacles; the goal pose needs both segments bent, so the robot must
# soften, shape, solidify and then drive. The default scenario of `twosr simulate`.
name: open_floor
random_seed: 0
workspace: {x_min: -0.7, x_max: 0.7, y_min: -0.7, y_max: 0.7}
obstacles: []
initial_configuration: [0.0, 0.0, 0.0, 0.0, 0.0]
goal: {configuration: [0.20, 0.15, 0.5, 10.0, -8.0]}
duration_s: 300.0
# Open-loop replay used by `twosr simulate --controller schedule`: stiffness 1 asks the FSM to
# melt, 0 to solidify, so the schedule waits for the bridge (about 48 s to melt from 20 degC,
# 51 s / 74 s to solidify): drive rigid, melt segment 1, bend it with the head LU, solidify,
# drive on.
schedule:
  - {duration_s: 4.0, velocity_command: [0.04, 0.02, 0.1, 0.0, 0.0], stiffness: [0, 0]}
  - {duration_s: 55.0, velocity_command: [0.0, 0.0, 0.0, 0.0, 0.0], stiffness: [1, 0]}
  - {duration_s: 3.5, velocity_command: [0.0, 0.0, 0.0, -0.01, 0.0], stiffness: [1, 0]}
  - {duration_s: 60.0, velocity_command: [0.0, 0.0, 0.0, 0.0, 0.0], stiffness: [0, 0]}
  - {duration_s: 4.0, velocity_command: [0.03, 0.0, -0.15, 0.0, 0.0], stiffness: [0, 0]}
