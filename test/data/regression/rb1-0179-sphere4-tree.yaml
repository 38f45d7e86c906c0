# Drawn by benchmarks/robustness.py --seed 1 --legacy (the paper's law and QP): a scenario that failed there.
# metadata: {"seed": 1, "shape": "sphere", "graph": "tree", "n": 4, "preset": "drones2024", "spacing": 1.37, "leaders": 1, "demand": 2.1118, "demand_achieved": 2.1118, "demand_xyz": [1.9293, 2.1118, 0.1338], "demand_axis": "y", "axes": "pitch+yaw", "rotate_back": false, "translation_dir": [0.8726, 0.483, 0.0729], "translation_share": 0.4522, "max_angle_rad": 1.044, "motion_end_s": 7.32, "duration": 13.3, "final_speed": 4.440892098500626e-16, "index": 179, "name": "rb1-0179-sphere4-tree"}
# failed ref_pd: QP infeasible
# failed proposed: over the limits, QP infeasible
name: rb1-0179-sphere4-tree
vehicle: drones2024
duration: 13.3
dt: 0.01
formation:
- [0.227931, -0.451523, 0.683027]
- [-0.781123, 0.500072, 0.227676]
- [0.856286, 0.35637, -0.227676]
- [-0.303093, -0.404919, -0.683027]
graph:
  edges:
  - [1, 3]
  - [2, 4]
  - [3, 4]
  leader: [4]
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:
  - - 0.57
    - 1.68
    - [0.471881, 0.261177, 0.039408, 0.0, 0.0, 0.0]
  - - 6.21
    - 7.32
    - [-0.471881, -0.261177, -0.039408, -0.0, -0.0, -0.0]
  - - 2.74
    - 4.34
    - [0.0, 0.0, 0.0, 0.0, -0.407841, 0.345112]
  - - 4.34
    - 5.94
    - [-0.0, -0.0, -0.0, -0.0, 0.407841, -0.345112]
