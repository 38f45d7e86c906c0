# Drawn by benchmarks/robustness.py --seed 1 --legacy (the paper's law and QP): a scenario that failed there.
# metadata: {"seed": 1, "shape": "circle", "graph": "tree", "n": 4, "preset": "petit2016", "spacing": 0.812, "leaders": 2, "demand": 4.3186, "demand_achieved": 4.3188, "demand_xyz": [4.3188, 2.0781, 1.2914], "demand_axis": "x", "axes": "pitch+yaw", "rotate_back": true, "translation_dir": [-0.5667, 0.2852, -0.773], "translation_share": 0.7344, "max_angle_rad": 0.659, "motion_end_s": 11.97, "duration": 16.5, "final_speed": 1.887379141862766e-15, "index": 243, "name": "rb1-0243-circle4-tree"}
# failed traditional: diverged
# failed no_ref: diverged
# failed ref_pd: diverged
# failed proposed: diverged
# failed leader_follower: diverged, separation breaches
name: rb1-0243-circle4-tree
vehicle: petit2016
duration: 16.5
dt: 0.01
formation:
- [0.574171, -0.0, 0.0]
- [0.0, 0.574171, 0.0]
- [-0.574171, 0.0, 0.0]
- [-0.0, -0.574171, 0.0]
graph:
  edges:
  - [1, 2]
  - [1, 4]
  - [2, 3]
  leader: [1, 2]
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:
  - - 0.53
    - 2.26
    - [-1.459361, 0.734583, -1.990699, 0.0, 0.0, 0.0]
  - - 8.44
    - 10.17
    - [1.459361, -0.734583, 1.990699, -0.0, -0.0, -0.0]
  - - 5.62
    - 6.57
    - [0.0, 0.0, 0.0, 0.0, -0.730603, -0.60764]
  - - 6.57
    - 7.52
    - [-0.0, -0.0, -0.0, -0.0, 0.730603, 0.60764]
  - - 10.07
    - 11.02
    - [-0.0, -0.0, -0.0, -0.0, 0.730603, 0.60764]
  - - 11.02
    - 11.97
    - [0.0, 0.0, 0.0, 0.0, -0.730603, -0.60764]
