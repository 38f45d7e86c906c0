# Drawn by benchmarks/robustness.py --seed 1 --legacy (the paper's law and QP): a scenario that failed there.
# metadata: {"seed": 1, "shape": "circle", "graph": "near", "n": 6, "preset": "petit2016", "spacing": 0.892, "leaders": 3, "k": 3, "demand": 1.6324, "demand_achieved": 1.6324, "demand_xyz": [0.4937, 1.6324, 0.6642], "demand_axis": "y", "axes": "roll", "rotate_back": true, "translation_dir": [-0.285, 0.4536, 0.8444], "translation_share": 0.6236, "max_angle_rad": 1.061, "motion_end_s": 10.54, "duration": 16.4, "final_speed": 1.1102230246251565e-15, "index": 177, "name": "rb1-0177-circle6-near"}
# failed ref_pd: over the limits, QP infeasible
# failed proposed: over the limits, QP infeasible
name: rb1-0177-circle6-near
vehicle: petit2016
duration: 16.4
dt: 0.01
formation:
- [0.892, -0.0, 0.0]
- [0.446, 0.772495, 0.0]
- [-0.446, 0.772495, 0.0]
- [-0.892, 0.0, 0.0]
- [-0.446, -0.772495, 0.0]
- [0.446, -0.772495, 0.0]
graph:
  edges:
  - [1, 2]
  - [1, 3]
  - [1, 5]
  - [1, 6]
  - [2, 3]
  - [2, 4]
  - [3, 4]
  - [4, 5]
  - [4, 6]
  - [5, 6]
  leader: [2, 4, 6]
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:
  - - 0.8
    - 2.53
    - [-0.242385, 0.385791, 0.718189, 0.0, 0.0, 0.0]
  - - 4.8
    - 6.53
    - [0.242385, -0.385791, -0.718189, -0.0, -0.0, -0.0]
  - - 2.3
    - 3.61
    - [0.0, 0.0, 0.0, 0.617986, 0.0, 0.0]
  - - 3.61
    - 4.92
    - [-0.0, -0.0, -0.0, -0.617986, -0.0, -0.0]
  - - 7.92
    - 9.23
    - [-0.0, -0.0, -0.0, -0.617986, -0.0, -0.0]
  - - 9.23
    - 10.54
    - [0.0, 0.0, 0.0, 0.617986, 0.0, 0.0]
