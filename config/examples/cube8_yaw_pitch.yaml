# A 2 m cube of eight UAVs yawing and pitching while it translates; two UAVs hear the leader.
name: cube8-yaw
vehicle: drones2024
duration: 14.0
dt: 0.01
formation:
  - [1, 1, 1]
  - [1, -1, 1]
  - [-1, -1, 1]
  - [-1, 1, 1]
  - [1, 1, -1]
  - [1, -1, -1]
  - [-1, -1, -1]
  - [-1, 1, -1]
graph:
  edges: [[1, 2], [2, 3], [3, 4], [4, 1], [1, 5], [2, 6], [3, 7], [4, 8], [5, 6], [6, 7], [7, 8]]
  leader: [1, 7]
reference:
  start: [0, 0, 5, 0, 0, 0]
  accel:
    - [0, 2, [0, 0.4, 0.5, 0, 0, 0]]
    - [3, 4, [0, 0, 0, 0, 0, 1.0]]
    - [4, 5, [0, 0, 0, 0, 0, -1.0]]
    - [6, 7, [0, 0, 0, 0, 0.8, 0]]
    - [7, 8, [0, 0, 0, 0, -0.8, 0]]
    - [9, 11, [0, -0.4, -0.5, 0, 0, 0]]
