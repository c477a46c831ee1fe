# Open floor: no obstacles; the goal pose needs both segments bent, so the robot must
# soften, shape, solidify and then drive. The default scenario of `twosr simulate`.
name: open_floor
random_seed: 0
workspace: {x_min: -0.7, x_max: 0.7, y_min: -0.7, y_max: 0.7}
obstacles: []
initial_configuration: [0.0, 0.0, 0.0, 0.0, 0.0]
goal: {configuration: [0.20, 0.15, 0.5, 10.0, -8.0]}
duration_s: 300.0
# Open-loop replay used when the diagram is built with `controller="schedule"`:
# drive rigid, bend segment 1 with the head LU, bend segment 2 with the tail LU, drive on.
schedule:
  - {duration_s: 4.0, velocity_command: [0.04, 0.02, 0.1, 0.0, 0.0], stiffness: [0, 0]}
  - {duration_s: 3.5, velocity_command: [0.0, 0.0, 0.0, -0.01, 0.0], stiffness: [1, 0]}
  - {duration_s: 3.0, velocity_command: [0.0, 0.0, 0.0, 0.0, -0.01], stiffness: [0, 1]}
  - {duration_s: 4.0, velocity_command: [0.03, 0.0, -0.15, 0.0, 0.0], stiffness: [0, 0]}
