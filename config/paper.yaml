# Paper scenario (Huang et al. 2024, section 6; thesis 5.2): six UAVs in a line along y,
# 0.8 m apart, rolling the line by 90 degrees while climbing and moving forward.
name: paper-line6
vehicle: drones2024
duration: 12.0          # s
dt: 0.01                # control and communication period, s
formation:              # r_rel,i in the reference frame, m (UAV 1 first)
  - [0.0, 2.0, 0.0]
  - [0.0, 1.2, 0.0]
  - [0.0, 0.4, 0.0]
  - [0.0, -0.4, 0.0]
  - [0.0, -1.2, 0.0]
  - [0.0, -2.0, 0.0]
graph:
  edges: [[1, 2], [1, 3], [1, 6], [6, 4], [4, 5]]   # undirected UAV-UAV links, 1-based
  leader: [1]                                       # UAVs linked to the virtual leader
reference:
  start: [0, 0, 0, 0, 0, 0]                         # xi_r(0) = [x, y, z, alpha, beta, gamma]
  accel:                                            # piecewise-constant xi_r'': [t_from, t_to, [6]]
    - [0, 2, [0.5, 0, 1.5, 0, 0, 0]]
    - [4, 5, [0, 0, 0, 1.5707963267948966, 0, 0]]
    - [5, 6, [0, 0, 0, -1.5707963267948966, 0, 0]]
    - [8, 10, [0, 0, -1.5, 0, 0, 0]]
tuned: tuned/paper.yaml   # parameters of --variant proposed (uav-formation tune, see docs/tuning.md)
