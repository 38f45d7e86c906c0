# uav-formation on the real ROS 2 Jazzy distribution: system rclpy, the ros2 CLI and SROS2.
# Build from the repository root:  docker build -f docker/Dockerfile -t uav-formation .
# The project is installed without its `ros` extra, so none of the PyPI ROS wheels are
# pulled: rclpy, rmw_fastrtps_cpp (with DDS-Security) and the messages come from apt.
FROM ros:jazzy-ros-base-noble

ENV DEBIAN_FRONTEND=noninteractive \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1 \
    PYTHONUNBUFFERED=1

SHELL ["/bin/bash", "-o", "pipefail", "-c"]

# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends \
        python3-venv \
        ros-jazzy-domain-coordinator \
        ros-jazzy-diagnostic-msgs \
        ros-jazzy-rosbag2-storage-mcap \
        ros-jazzy-sros2 \
        ros-jazzy-visualization-msgs \
        iproute2 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/uav-formation
COPY pyproject.toml constraints.txt README.md ./
COPY src ./src
COPY config ./config

# A venv that also sees the system site-packages (rclpy and the messages, through the
# PYTHONPATH /ros_entrypoint.sh sets); the pins are the project's constraints.txt.
RUN python3 -m venv --system-site-packages /opt/venv \
    && /opt/venv/bin/pip install "pip==26.3" \
    && /opt/venv/bin/pip install -c constraints.txt .

ENV PATH=/opt/venv/bin:$PATH \
    RMW_IMPLEMENTATION=rmw_fastrtps_cpp

# /ros_entrypoint.sh (from the base image) sources /opt/ros/jazzy/setup.bash first.
CMD ["uav-formation", "--help"]
