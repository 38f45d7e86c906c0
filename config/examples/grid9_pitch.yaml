# A 3x3 grid in the x-y plane pitching by 90 degrees about y on the thesis quadrotor.
name: grid9-pitch
vehicle: petit2016
duration: 12.0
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
  edges: [[1, 2], [2, 3], [4, 5], [5, 6], [7, 8], [8, 9], [2, 5], [5, 8]]
  leader: [5]
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:
    - [0, 2, [-0.3, 0.3, 0.5, 0, 0, 0]]
    - [3, 4, [0, 0, 0, 0, 1.5707963267948966, 0]]
    - [4, 5, [0, 0, 0, 0, -1.5707963267948966, 0]]
    - [7, 9, [0.3, -0.3, -0.5, 0, 0, 0]]
