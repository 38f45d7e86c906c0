# A scenario that diverges: the test of health monitoring (test/test_health.py).
# A 3x3 grid, 1 m apart, every UAV linked to the ones beside it (rows and columns),
# the virtual leader linked to the centre UAV. With the paper's plain consensus law
# (rate_self_weight 0, written out on purpose) the discrete consensus step is unstable
# on this graph: the frame estimates, and the UAVs with them, run away exponentially.
name: diverging-grid9
vehicle: petit2016
duration: 15.0
dt: 0.01
formation:
  - [-1, -1, 0]
  - [-1, 0, 0]
  - [-1, 1, 0]
  - [0, -1, 0]
  - [0, 0, 0]
  - [0, 1, 0]
  - [1, -1, 0]
  - [1, 0, 0]
  - [1, 1, 0]
graph:
  edges: [[1, 2], [2, 3], [4, 5], [5, 6], [7, 8], [8, 9],
          [1, 4], [4, 7], [2, 5], [5, 8], [3, 6], [6, 9]]
  leader: [5]
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:                  # a short roll and pitch swing
    - [1.0, 1.5, [0, 0, 0, 0.5, 0.5, 0]]
    - [1.5, 2.0, [0, 0, 0, -0.5, -0.5, 0]]
consensus:
  rate_self_weight: 0
