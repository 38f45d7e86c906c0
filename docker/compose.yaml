# The demo mission in a container with the real ROS 2 CLI next to it.
#
#   docker compose -f docker/compose.yaml up -d --build
#   docker compose -f docker/compose.yaml exec cli ros2 topic list
#   docker compose -f docker/compose.yaml exec cli ros2 topic echo /uav_1/state --once
#   docker compose -f docker/compose.yaml exec cli ros2 topic hz /uav_1/state
#   docker compose -f docker/compose.yaml exec cli ros2 bag info runs/docker-lockstep
#   docker compose -f docker/compose.yaml down
#
#   docker compose -f docker/compose.yaml run --rm smoke     # check the image, exits non-zero on any failure
#
# `mission` first flies the paper scenario in lockstep (a finished bag for `ros2 bag
# info`), then a 10-minute realtime mission to inspect live. `cli` shares its network
# and IPC namespaces, so localhost discovery and shared memory work between the two.
name: uav-formation

x-ros-env: &ros-env
  ROS_DOMAIN_ID: "42"
  ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST

services:
  mission:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: uav-formation:latest
    environment: *ros-env
    ipc: shareable
    volumes:
      - ../runs:/opt/uav-formation/runs
    command:
      - bash
      - -c
      - >-
        uav-formation run --config config/paper.yaml --mode lockstep --domain 42
        --bag runs/docker-lockstep --overwrite &&
        uav-formation run --config config/paper.yaml --mode realtime --domain 42
        --set duration=600 --bag runs/docker-live --overwrite

  cli:
    image: uav-formation:latest
    depends_on:
      - mission
    network_mode: service:mission
    ipc: service:mission
    environment: *ros-env
    volumes:
      - ../runs:/opt/uav-formation/runs
    working_dir: /opt/uav-formation
    command: ["sleep", "infinity"]

  # Every step the README relies on, in order, stopping at the first that fails (bash -e):
  # the ROS CLI and rclpy found without the entrypoint, a short lockstep mission, its bag
  # read by rosbag2 itself.
  smoke:
    image: uav-formation:latest
    profiles: [smoke]
    entrypoint: []
    environment:
      ROS_DOMAIN_ID: "43"
      ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
    working_dir: /opt/uav-formation
    command:
      - bash
      - -euo
      - pipefail
      - -c
      - >-
        ros2 pkg prefix rclpy &&
        python -c "import rclpy, uav_sim" &&
        uav-formation run --config config/paper.yaml --mode lockstep --domain 43
        --set duration=2 --bag /tmp/smoke --overwrite &&
        ros2 bag info /tmp/smoke &&
        echo "smoke: ok"
