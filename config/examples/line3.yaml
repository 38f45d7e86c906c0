# Three UAVs in a short line: the small mission the test suite flies as a ROS 2 graph.
name: line3
vehicle: drones2024
duration: 2.0
dt: 0.01
formation: [[0, 0.8, 0], [0, 0, 0], [0, -0.8, 0]]
graph: {edges: [[1, 2], [2, 3]], leader: [1]}
reference:
  start: [0, 0, 0, 0, 0, 0]
  accel:
    - [0, 0.5, [0.3, 0, 0.5, 0, 0, 0]]
    - [0.5, 1.0, [0, 0, 0, 1.0, 0, 0]]
    - [1.0, 1.5, [0, 0, 0, -1.0, 0, 0]]
