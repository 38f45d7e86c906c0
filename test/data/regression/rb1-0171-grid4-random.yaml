# Drawn by benchmarks/robustness.py --seed 1 --legacy (the paper's law and QP): a scenario that failed there.
# metadata: {"seed": 1, "shape": "grid", "graph": "random", "n": 4, "preset": "petit2016", "spacing": 1.056, "leaders": 1, "demand": 4.729, "demand_achieved": 4.729, "demand_xyz": [3.4017, 4.729, 1.1316], "demand_axis": "y", "axes": "roll+pitch+yaw", "rotate_back": true, "translation_dir": [-0.0727, 0.8091, -0.5832], "translation_share": 0.2749, "max_angle_rad": 0.893, "motion_end_s": 9.29, "duration": 13.1, "final_speed": 4.996003610813204e-16, "index": 171, "name": "rb1-0171-grid4-random"}
# failed ref_pd: over the limits, QP infeasible
# failed proposed: over the limits, QP infeasible
name: rb1-0171-grid4-random
vehicle: petit2016
duration: 13.1
dt: 0.01
formation:
- [-0.528, -0.528, 0.0]
- [-0.528, 0.528, 0.0]
- [0.528, -0.528, 0.0]
- [0.528, 0.528, 0.0]
graph:
  edges:
  - [1, 2]
  - [1, 3]
  - [2, 3]
  - [2, 4]
  leader: [4]
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:
  - - 0.96
    - 2.19
    - [-0.035533, 0.395459, -0.285057, 0.0, 0.0, 0.0]
  - - 8.06
    - 9.29
    - [0.035533, -0.395459, 0.285057, -0.0, -0.0, -0.0]
  - - 1.11
    - 2.01
    - [0.0, 0.0, 0.0, -0.96093, -1.101937, -0.829695]
  - - 2.01
    - 2.91
    - [-0.0, -0.0, -0.0, 0.96093, 1.101937, 0.829695]
  - - 5.91
    - 6.81
    - [-0.0, -0.0, -0.0, 0.96093, 1.101937, 0.829695]
  - - 6.81
    - 7.71
    - [0.0, 0.0, 0.0, -0.96093, -1.101937, -0.829695]
