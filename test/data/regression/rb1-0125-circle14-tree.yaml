# Drawn by benchmarks/robustness.py --seed 1 --legacy (the paper's law and QP): a scenario that failed there.
# metadata: {"seed": 1, "shape": "circle", "graph": "tree", "n": 14, "preset": "petit2016", "spacing": 1.156, "leaders": 1, "demand": 4.8093, "demand_achieved": 4.8093, "demand_xyz": [2.2685, 4.8093, 0.9056], "demand_axis": "y", "axes": "roll", "rotate_back": false, "translation_dir": [0.6623, -0.7416, 0.1069], "translation_share": 0.5265, "max_angle_rad": 0.619, "motion_end_s": 6.53, "duration": 15.6, "final_speed": 4.440892098500626e-16, "index": 125, "name": "rb1-0125-circle14-tree"}
# failed no_ref: diverged
# failed ref_pd: diverged, separation breaches
# failed proposed: diverged, separation breaches
name: rb1-0125-circle14-tree
vehicle: petit2016
duration: 15.6
dt: 0.01
formation:
- [2.597508, -0.0, 0.0]
- [2.340274, 1.127017, 0.0]
- [1.61952, 2.030814, 0.0]
- [0.578, 2.532383, 0.0]
- [-0.578, 2.532383, 0.0]
- [-1.61952, 2.030814, 0.0]
- [-2.340274, 1.127017, 0.0]
- [-2.597508, 0.0, 0.0]
- [-2.340274, -1.127017, 0.0]
- [-1.61952, -2.030814, 0.0]
- [-0.578, -2.532383, 0.0]
- [0.578, -2.532383, 0.0]
- [1.61952, -2.030814, 0.0]
- [2.340274, -1.127017, 0.0]
graph:
  edges:
  - [1, 2]
  - [2, 3]
  - [3, 4]
  - [4, 5]
  - [5, 6]
  - [6, 7]
  - [7, 8]
  - [8, 9]
  - [9, 10]
  - [10, 11]
  - [11, 12]
  - [12, 13]
  - [13, 14]
  leader: [4]
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:
  - - 0.76
    - 2.26
    - [1.113642, -1.24691, 0.179797, 0.0, 0.0, 0.0]
  - - 5.03
    - 6.53
    - [-1.113642, 1.24691, -0.179797, -0.0, -0.0, -0.0]
  - - 0.05
    - 1.16
    - [0.0, 0.0, 0.0, -0.50199, 0.0, 0.0]
  - - 1.16
    - 2.27
    - [-0.0, -0.0, -0.0, 0.50199, -0.0, -0.0]
