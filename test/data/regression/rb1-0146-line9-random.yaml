# Drawn by benchmarks/robustness.py --seed 1 --legacy (the paper's law and QP): a scenario that failed there.
# metadata: {"seed": 1, "shape": "line", "graph": "random", "n": 9, "preset": "drones2024", "spacing": 1.133, "leaders": 3, "demand": 3.9232, "demand_achieved": 3.9231, "demand_xyz": [3.9231, 0.8657, 0.4556], "demand_axis": "x", "axes": "roll+yaw", "rotate_back": true, "translation_dir": [0.7028, -0.0943, -0.7051], "translation_share": 0.652, "max_angle_rad": 0.157, "motion_end_s": 7.32, "duration": 12.4, "final_speed": 5.551115123125783e-17, "index": 146, "name": "rb1-0146-line9-random"}
# failed no_ref: diverged
# failed ref_pd: diverged
# failed leader_follower: diverged
name: rb1-0146-line9-random
vehicle: drones2024
duration: 12.4
dt: 0.01
formation:
- [0.0, 4.532, 0.0]
- [0.0, 3.399, 0.0]
- [0.0, 2.266, 0.0]
- [0.0, 1.133, 0.0]
- [0.0, 0.0, 0.0]
- [0.0, -1.133, 0.0]
- [0.0, -2.266, 0.0]
- [0.0, -3.399, 0.0]
- [0.0, -4.532, 0.0]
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
  leader: [6, 8, 9]
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:
  - - 0.47
    - 2.51
    - [1.402236, -0.188145, -1.406913, 0.0, 0.0, 0.0]
  - - 3.26
    - 5.3
    - [-1.402236, 0.188145, 1.406913, -0.0, -0.0, -0.0]
  - - 2.85
    - 3.92
    - [0.0, 0.0, 0.0, 0.137321, 0.0, -0.111351]
  - - 3.92
    - 4.99
    - [-0.0, -0.0, -0.0, -0.137321, -0.0, 0.111351]
  - - 5.18
    - 6.25
    - [-0.0, -0.0, -0.0, -0.137321, -0.0, 0.111351]
  - - 6.25
    - 7.32
    - [0.0, 0.0, 0.0, 0.137321, 0.0, -0.111351]
