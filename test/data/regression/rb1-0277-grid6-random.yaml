# Drawn by benchmarks/robustness.py --seed 1 --legacy (the paper's law and QP): a scenario that failed there.
# metadata: {"seed": 1, "shape": "grid", "graph": "random", "n": 6, "preset": "drones2024", "spacing": 1.083, "leaders": 3, "demand": 4.9922, "demand_achieved": 4.9922, "demand_xyz": [4.9922, 3.8279, 0.5168], "demand_axis": "x", "axes": "roll+pitch+yaw", "rotate_back": true, "translation_dir": [0.9223, 0.3419, -0.18], "translation_share": 0.5174, "max_angle_rad": 1.345, "motion_end_s": 13.92, "duration": 19.0, "final_speed": 1.5543122344752192e-15, "index": 277, "name": "rb1-0277-grid6-random"}
# failed traditional: separation breaches
# failed no_ref: separation breaches
# failed ref_pd: over the limits, QP infeasible
# failed leader_follower: diverged
name: rb1-0277-grid6-random
vehicle: drones2024
duration: 19.0
dt: 0.01
formation:
- [-0.5415, -1.083, 0.0]
- [-0.5415, 0.0, 0.0]
- [-0.5415, 1.083, 0.0]
- [0.5415, -1.083, 0.0]
- [0.5415, 0.0, 0.0]
- [0.5415, 1.083, 0.0]
graph:
  edges:
  - [1, 2]
  - [1, 4]
  - [2, 3]
  - [2, 5]
  - [2, 6]
  - [3, 5]
  - [3, 6]
  - [5, 6]
  leader: [1, 3, 6]
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:
  - - 0.38
    - 2.42
    - [0.996261, 0.3693, -0.194454, 0.0, 0.0, 0.0]
  - - 7.42
    - 9.46
    - [-0.996261, -0.3693, 0.194454, -0.0, -0.0, -0.0]
  - - 6.16
    - 7.35
    - [0.0, 0.0, 0.0, -0.489697, 0.949462, 0.312607]
  - - 7.35
    - 8.54
    - [-0.0, -0.0, -0.0, 0.489697, -0.949462, -0.312607]
  - - 11.54
    - 12.73
    - [-0.0, -0.0, -0.0, 0.489697, -0.949462, -0.312607]
  - - 12.73
    - 13.92
    - [0.0, 0.0, 0.0, -0.489697, 0.949462, 0.312607]
